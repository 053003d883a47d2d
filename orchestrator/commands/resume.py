"""``handshake resume SESSION_DIR``: continue an interrupted session.

After a crash, a power loss or an abort, the run continues at the interrupted trial with the
same frozen schedule: completed trials are kept, the interrupted one is redone (its partial
CSV is kept aside, never overwritten), and the resume is recorded in the journal and manifest.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from orchestrator.commands import refuses_on_launch_error
from orchestrator.commands.options import add_host_arguments, add_lsl_arguments
from orchestrator.core.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the resume options."""
    parser.add_argument("session", type=Path, help="the session folder to continue")
    parser.add_argument("--dry-run", action="store_true",
                        help="continue on the simulated rig (for sessions made by dry-run)")
    parser.add_argument("--realtime", action="store_true",
                        help="with --dry-run: pace at wall-clock speed")
    parser.add_argument("--hand", help="hand port or URL (real rig; default: the session's "
                                       "rig profile's, kept in the session as rig.yaml)")
    parser.add_argument("--sensors", help="sensor board port or URL (real rig)")
    parser.add_argument("--quiet", action="store_true",
                        help="print only the session path (a --realtime run at a terminal "
                             "still shows the live panel: the operator's x key is on it)")
    add_host_arguments(parser, real_rig=True)
    add_lsl_arguments(parser)


@refuses_on_launch_error
def run(args: argparse.Namespace) -> int:
    """Reopen the session and run its remaining trials."""
    from orchestrator.commands import loaded_registry
    from orchestrator.commands.options import lab_options
    from orchestrator.commands.rig_option import cli_values
    from orchestrator.commands.sim_options import sim_run_options
    from orchestrator.lab.options import check_extra, lab_streams, resume_wait
    from orchestrator.run.launch import prepare_resume, report
    from orchestrator.simulation.rig import clock_for

    lab = lab_options(args)
    check_extra(lab)
    reg = loaded_registry()
    dry = args.dry_run or _was_dry_run(args.session)
    if not dry:
        from orchestrator.run.launch import load_checked_protocol, session_rig
        from orchestrator.run.rig import check_real_ports

        protocol = Path(args.session) / "protocol.yaml"
        if protocol.is_file():  # else prepare_resume says what is missing
            lay = session_rig(Path(args.session), load_checked_protocol(protocol, reg), None)
            hw = lay.protocol.hardware
            check_real_ports(hw, hand_url=args.hand, sensors_url=args.sensors,
                             command="resume",
                             where={"--hand": lay.values["hardware.hand.port"].at,
                                    "--sensors": lay.values["hardware.sensors.port"].at})
            from orchestrator.control.clock import MonotonicClock
            from orchestrator.recording.resume_state import open_at_once
            from orchestrator.run.rig import open_devices

            once = MonotonicClock()
            hand, _board = open_devices(lay.protocol, once, hand_url=args.hand)  # not opened yet
            open_at_once(hand, once)  # the last run may have died with the hand closed
    clock = clock_for(args.realtime or not dry)
    check = _check_host(args, dry, reg)  # exit 2 here leaves the session untouched
    prepared = prepare_resume(args.session, clock, "dry-run" if dry else "run",
                              cli=cli_values(args), registry=reg)
    from orchestrator.doctor import preflight

    preflight.record(check, prepared.session)
    args.sessions = Path(args.session).resolve().parent.parent
    lab = resume_wait(lab, args.session)
    with lab_streams(lab, prepared, clock, "dry-run" if dry else "run") as tap:
        if dry:
            from orchestrator.simulation.rig import build_sim_rig, run_prepared

            rig = build_sim_rig(prepared, clock)
            outcome = run_prepared(prepared, rig, clock, sim_run_options(args), lab=tap)
        else:
            from orchestrator.commands.run import run_on_rig

            outcome = run_on_rig(prepared, clock, args, lab=tap)
    report(outcome)
    return ExitCode(outcome.exit_code)


def _check_host(args: argparse.Namespace, dry: bool, registry: Any) -> Any:
    """As ``run`` does (real rig) or ``dry-run`` (simulated), on the session's protocol copy."""
    protocol_copy = Path(args.session) / "protocol.yaml"
    from orchestrator.commands.options import check_host
    from orchestrator.doctor.preflight import HostCheck

    if not protocol_copy.is_file():
        return HostCheck()  # prepare_resume says what is wrong with the folder
    return check_host(args, protocol_copy, real_rig=not dry, registry=registry)


def _was_dry_run(session: Path) -> bool:
    import json

    try:
        return json.loads((Path(session) / "manifest.json").read_text()).get("mode") == "dry-run"
    except (OSError, ValueError):
        return False
