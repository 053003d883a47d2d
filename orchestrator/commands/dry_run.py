"""``handshake dry-run PROTOCOL``: the whole protocol on the simulated rig.

The production drivers talk, byte for byte, to in-process emulated devices (``qbsim://``,
``fsrsim://``) whose physics is a simulated participant's hand; a simulated operator presses
the keys. On the virtual clock (default) it runs as fast as the CPU allows; ``--realtime``
paces it at wall-clock speed with the live panel and the keyboard. A real session folder is
written; its path is the last line printed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from orchestrator.commands import refuses_on_launch_error
from orchestrator.commands.options import add_host_arguments, add_lsl_arguments
from orchestrator.core.exit_codes import ExitCode
from orchestrator.scripting import next_simulated_id as next_simulated_id  # re-exported


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the dry-run options."""
    parser.add_argument("protocol", help="protocol YAML file, e.g. protocols/user_study.yaml")
    parser.add_argument("--participant", default=None,
                        help="pseudonymous participant id (default: the next free simNN in "
                             "--sessions, so repeated dry runs are new simulated people)")
    parser.add_argument("--seed", type=int, default=None,
                        help="seed for the simulated participant and the schedule "
                             "(default: the protocol's)")
    parser.add_argument("--sessions", type=Path, default=Path("sessions"),
                        help="where session folders go (default ./sessions)")
    parser.add_argument("--realtime", action="store_true",
                        help="pace at wall-clock speed, with the live panel and the keyboard")
    parser.add_argument("--operator", choices=("simulated", "keyboard"), default=None,
                        help="who presses the keys (default: simulated; keyboard lets you "
                             "play the operator at a terminal, and implies --realtime)")
    parser.add_argument("--quiet", action="store_true",
                        help="print only the session path (a --realtime run at a terminal "
                             "still shows the live panel: the operator's x key is on it)")
    parser.add_argument("--info", action="append", default=[], metavar="ID=VALUE",
                        help="participant information the protocol asks for; what is not given "
                             "is made up for the simulated participant")
    parser.add_argument("--skip-checklist", action="store_true",
                        help="do not ask the pre-run checklist (--realtime on a terminal asks "
                             "it; otherwise it is recorded as skipped by the simulated operator)")
    parser.add_argument("--wiretap", metavar="PATH", default=None,
                        help="diagnostics: append '<monotonic_ns> <hex>' for every frame the "
                             "emulated hand receives to PATH")
    from orchestrator.commands import rig_option

    rig_option.add_argument(parser, real=False)
    add_host_arguments(parser, real_rig=False)
    add_lsl_arguments(parser)


@refuses_on_launch_error
def run(args: argparse.Namespace) -> int:
    """Run the protocol on the simulated rig."""
    from orchestrator.commands import loaded_registry
    from orchestrator.commands.options import check_host, lab_options
    from orchestrator.commands.rig_option import cli_values, rig_of
    from orchestrator.commands.sim_options import sim_run_options
    from orchestrator.doctor import preflight
    from orchestrator.lab.options import check_extra, lab_streams
    from orchestrator.run.launch import LaunchError, prepare_new, report
    from orchestrator.simulation.rig import (
        build_sim_rig,
        clock_for,
        run_prepared,
        simulated_answers,
    )

    if args.participant is None:
        args.participant = next_simulated_id(args.sessions)
    lab = lab_options(args)
    check_extra(lab)  # --lsl without the extra: exit 2 before any folder or port
    if args.operator == "keyboard":  # a human operator needs the panel and real time
        if not sys.stdin.isatty():
            raise LaunchError("--operator keyboard needs a terminal to read the keys from "
                              "(stdin is not one); leave it out to let the simulated operator "
                              "press them")
        args.realtime = True
    reg = loaded_registry()
    rig = rig_of(args, real=False)  # a bad profile: exit 2 before anything else
    clock = clock_for(args.realtime)
    # --rt refused: exit 2 before any folder or port (the protocol's realtime: with --realtime)
    check = check_host(args, args.protocol, real_rig=False, registry=reg)
    from orchestrator.spec.participant_info import InfoError, parse_assignments

    try:
        info = parse_assignments(args.info)
    except InfoError as exc:
        raise LaunchError(str(exc)) from None
    info = simulated_answers(args.protocol, args.participant, args.seed, info, reg)
    prepared = prepare_new(args.protocol, args.participant, args.sessions, clock,
                           seed=args.seed, mode="dry-run", info=info, rig=rig,
                           cli=cli_values(args), registry=reg)
    preflight.record(check, prepared.session)
    try:
        late = _checklist(prepared, args)
    except LaunchError as exc:  # a folder kept (it had data) is named in the message
        print(exc, file=sys.stderr)
        return ExitCode(exc.exit_code)
    with lab_streams(lab, prepared, clock, "dry-run") as tap:
        rig = build_sim_rig(prepared, clock, seed=args.seed, wiretap=args.wiretap)
        outcome = run_prepared(prepared, rig, clock, sim_run_options(args), lab=tap, late=late)
    report(outcome)
    return ExitCode(outcome.exit_code)


def _checklist(prepared: object, args: argparse.Namespace) -> object:
    """The pre-run checklist: asked at a terminal with --realtime, else recorded as skipped.
    With you as the operator, the items that follow a phase are asked after it: the late
    part is returned (None when there is none)."""
    from orchestrator.operator.checklist import defers_calibration
    from orchestrator.operator.late_checklist import LateChecklist
    from orchestrator.run.rig import run_checklist

    session = prepared.session  # type: ignore[attr-defined]
    protocol = prepared.protocol  # type: ignore[attr-defined]
    if args.skip_checklist:
        run_checklist(session, skip=True, skip_reason="--skip-checklist (dry run)")
    elif args.realtime and sys.stdin.isatty():
        late = None
        if args.operator == "keyboard" and defers_calibration(protocol):
            late = LateChecklist(session)
        run_checklist(session, protocol=protocol, late=late)
        return late
    else:
        run_checklist(session, skip=True,
                      skip_reason="dry run: confirmed by the simulated operator")
    return None
