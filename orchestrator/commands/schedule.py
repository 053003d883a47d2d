"""``handshake schedule PROTOCOL --participant ID``: the frozen trial order a participant will
get, before any session (nothing is written, no port is opened).

    handshake schedule protocols/user_study.yaml --participant P01
    handshake schedule --study studies/s1 --participant P03     # the study's frozen order

The order is the one ``run`` and ``dry-run`` store in the manifest: the same function builds
both, from the same seed (the participant id, or ``--seed``), or from the study roster.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from orchestrator.core.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the schedule options."""
    parser.add_argument("protocol", nargs="?", help="protocol YAML file (not with --study)")
    parser.add_argument("--participant", required=True, help="pseudonymous participant id")
    parser.add_argument("--seed", type=int, default=None,
                        help="the --seed a run would be given (default: from the id)")
    parser.add_argument("--study", type=Path, default=None,
                        help="a study folder: its protocol and this participant's frozen order")
    parser.add_argument("--json", action="store_true", help="print the schedule as JSON")


def run(args: argparse.Namespace) -> int:
    """Print the schedule; exit 2 on bad input."""
    from orchestrator.commands import loaded_registry
    from orchestrator.protocol.schedule import build_schedule
    from orchestrator.run.launch import LaunchError, check_participant, load_checked_protocol
    from orchestrator.study.roster import StudyError

    reg = loaded_registry()
    try:
        order = None
        if args.study is not None:
            if args.protocol or args.seed is not None:
                raise StudyError("--study takes the protocol and order from the study; leave "
                                 "out PROTOCOL and --seed")
            from orchestrator.study.plan import checked_protocol
            from orchestrator.study.roster import load_study

            study = load_study(args.study)
            order = study.participant(args.participant).order or None
            protocol = checked_protocol(study, registry=reg)
        elif args.protocol:
            protocol = load_checked_protocol(args.protocol, reg)
            check_participant(args.participant)
        else:
            raise StudyError("give a PROTOCOL file, or --study DIR")
        schedule = build_schedule(protocol, args.participant, seed_override=args.seed,
                                  controller_order=order)
    except (LaunchError, StudyError) as exc:
        print(exc, file=sys.stderr)
        return exc.exit_code
    if args.json:
        print(json.dumps(schedule.to_json()))
        return ExitCode.OK
    from rich.table import Table

    from orchestrator.operator.table_console import table_console

    source = f"study {args.study}" if args.study else (
        f"seed {schedule.seed}" if schedule.seed is not None else "no seeded order")
    table = Table(title=f"{protocol.name} for {args.participant} ({source})")
    for col in ("trial", "phase", "kind", "controller", "repetition", "levels", "hold (s)"):
        table.add_column(col)
    for t in schedule.trials:
        levels = " ".join(map(str, t.levels[:6])) + (" ..." if len(t.levels) > 6 else "")
        table.add_row(str(t.index), t.phase_name, t.kind, t.controller or "-", str(t.repetition),
                      levels or "-", "-" if t.hold_s is None else f"{t.hold_s:g}")
    console = table_console()
    console.print(table)
    # the study's trials: those of the kind that declares its conditions
    study_order = [str(t.controller) for t in schedule.trials
                   if protocol.kind_of(t.phase_name).roles.conditions and t.controller]
    if study_order:
        console.print("controller order: " + " ".join(study_order), soft_wrap=True)
    return ExitCode.OK
