"""``handshake run PROTOCOL --participant ID``: a session on the real rig.

Validates the protocol before any port opens, asks the operator to confirm the pre-run
checklist (stored in the manifest), refuses to start when the hand or the board does not
answer (naming which and how to check it), then runs with the live panel; ``x`` stops it.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from orchestrator.commands import refuses_on_launch_error
from orchestrator.commands.options import add_host_arguments, add_lsl_arguments
from orchestrator.core.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the run options."""
    parser.add_argument("protocol", help="protocol YAML file, e.g. protocols/user_study.yaml")
    parser.add_argument("--participant", required=True, help="pseudonymous participant id")
    parser.add_argument("--hand", help="SoftHand port or URL, e.g. /dev/ttyUSB0 "
                                       "(default: the rig profile's devices.hand.port)")
    parser.add_argument("--sensors", help="sensor board port or URL, e.g. /dev/ttyACM0 "
                                          "(default: the rig profile's devices.sensors.port)")
    from orchestrator.commands import rig_option

    rig_option.add_argument(parser, real=True)
    parser.add_argument("--sessions", type=Path, default=Path("sessions"),
                        help="where session folders go (default ./sessions)")
    parser.add_argument("--seed", type=int, default=None, help="override the schedule's seed")
    parser.add_argument("--info", action="append", default=[], metavar="ID=VALUE",
                        help="participant information the protocol asks for (participant_info:"
                             "), e.g. --info handedness=right; asked at the terminal if missing")
    add_host_arguments(parser, real_rig=True)
    add_lsl_arguments(parser)


@refuses_on_launch_error
def run(args: argparse.Namespace) -> int:
    """Run the protocol on the real rig."""
    from orchestrator.commands import loaded_registry
    from orchestrator.commands.options import check_host, lab_options
    from orchestrator.commands.rig_option import cli_values, rig_of
    from orchestrator.control.clock import MonotonicClock
    from orchestrator.doctor import preflight
    from orchestrator.lab.options import check_extra, lab_streams
    from orchestrator.run.launch import load_checked_protocol, on_rig, prepare_new, report
    from orchestrator.run.rig import check_real_ports

    lab = lab_options(args)
    check_extra(lab)  # --lsl without the extra: exit 2 before any folder or port
    reg = loaded_registry()
    rig = rig_of(args, real=True)
    # the rig's refusals: exit 2 here
    lay = on_rig(load_checked_protocol(args.protocol, reg), rig)
    check_real_ports(lay.protocol.hardware, hand_url=args.hand, sensors_url=args.sensors,
                     where={"--hand": lay.values["hardware.hand.port"].at,
                            "--sensors": lay.values["hardware.sensors.port"].at})
    clock = MonotonicClock()
    # the real-time permission and the doctor: exit 2 here, no folder made, no port opened
    check = check_host(args, args.protocol, real_rig=True, registry=reg)
    prepared = prepare_new(args.protocol, args.participant, args.sessions, clock,
                           seed=args.seed, mode="run", info=_info(args, reg), rig=rig,
                           cli=cli_values(args), registry=reg)
    preflight.record(check, prepared.session)
    with lab_streams(lab, prepared, clock, "run") as tap:
        outcome = run_on_rig(prepared, clock, args, lab=tap)
    report(outcome)
    return ExitCode(outcome.exit_code)


def _info(args: argparse.Namespace, registry: Any) -> dict[str, str]:
    """``--info`` values, and at a terminal the protocol's missing fields asked one by one
    (before any port opens; ``x`` and Ctrl-C stop there too: ``operator.info_prompt``)."""
    import sys

    from orchestrator.operator.info_prompt import ask_missing
    from orchestrator.run.launch import LaunchError, load_checked_protocol
    from orchestrator.spec.participant_info import InfoError, parse_assignments

    try:
        given = parse_assignments(args.info)
    except InfoError as exc:
        raise LaunchError(str(exc)) from None
    if not sys.stdin.isatty():
        return given
    return ask_missing(load_checked_protocol(args.protocol, registry).participant_info, given)


def run_on_rig(prepared: Any, clock: Any, args: argparse.Namespace, lab: Any = None) -> Any:
    """Open the real devices and run, with the checklist, the live panel and the keys;
    ``lab`` taps the run for the LSL streams."""
    from orchestrator.lab.options import compose
    from orchestrator.operator.checklist import defers_calibration
    from orchestrator.operator.inputs import OperatorInput
    from orchestrator.operator.late_checklist import GatedBox, GatedInput, LateChecklist
    from orchestrator.operator.snapshot import SnapshotBox
    from orchestrator.protocol.registry import PluginError
    from orchestrator.run.launch import execute, refuse_unopened
    from orchestrator.run.realtime_request import wrap_around
    from orchestrator.run.rig import open_devices, operator_terminal, run_checklist

    try:
        hand, board = open_devices(prepared.protocol, clock, hand_url=getattr(args, "hand", None),
                                   sensors_url=getattr(args, "sensors", None))
    except PluginError as exc:  # a device kind's own code failed: one line, no empty folder
        refuse_unopened(prepared.session, exc)
    # a protocol that calibrates q0 asks "calibration is loaded" after that phase
    late = LateChecklist(prepared.session) if defers_calibration(prepared.protocol) else None
    inputs, box = ((GatedInput(late), GatedBox(late)) if late is not None else
                   (OperatorInput(), SnapshotBox()))
    return execute(prepared, clock=clock, hand=hand, board=board,
                   sessions_root=args.sessions, inputs=inputs, box=box, agent=late,
                   around=wrap_around(getattr(args, "realtime_plan", None), compose(
                       lambda orch: operator_terminal(inputs, box, protocol=orch.protocol),
                       lab)),
                   before_activate=lambda: run_checklist(
                       prepared.session, skip=False, protocol=prepared.protocol, late=late,
                       resuming=prepared.start_index is not None))
