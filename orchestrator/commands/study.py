"""``handshake study ...``: a whole within-subject study, not single sessions.

    handshake study init studies/s1 --protocol protocols/user_study.yaml --participants 10
    handshake study next studies/s1 --hand /dev/ttyUSB0 --sensors /dev/ttyACM0
    handshake study dry-run studies/s1 -j 2
    handshake study status studies/s1
    handshake study withdraw studies/s1 P04 --reason "felt unwell"
    handshake study analyze studies/s1 --pdf

The roster, the design and each participant's frozen controller order live in
``DIR/study.yaml``; what happened, in ``DIR/journal.jsonl``; the sessions under
``DIR/sessions/<id>/``. Bad input (an unknown id, a changed protocol, a busy study, a broken
roster) exits 2 with one line per problem, before anything is written or any port opened.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from orchestrator.commands.options import add_host_arguments, int_between
from orchestrator.core.exit_codes import ExitCode
from orchestrator.spec.bounds import MAX_JOBS, MAX_PARTICIPANTS
from orchestrator.study.roster import StudyError

if TYPE_CHECKING:
    from orchestrator.study.state import ParticipantState

WORKFLOW = """\
workflow:
  handshake study init DIR --protocol protocols/user_study.yaml --participants 10
  handshake study next DIR --hand /dev/ttyUSB0 --sensors /dev/ttyACM0   (or: study dry-run DIR -j 2)
  handshake study status DIR
  handshake study analyze DIR --pdf
The roster and each participant's frozen order: DIR/study.yaml; events: DIR/journal.jsonl."""


DIR_HELP = "the study folder (made by `handshake study init`, holding study.yaml)"


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the study sub-commands."""
    parser.epilog = WORKFLOW
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    sub = parser.add_subparsers(dest="study_command", metavar="STEP", required=True)
    p = sub.add_parser("init", help="create a study folder: roster, design, frozen orders",
                       description="Create DIR/study.yaml (roster P01..., the design, the "
                       "protocol's SHA-256, one frozen controller order per participant) and "
                       "DIR/sessions/.")
    p.add_argument("dir", type=Path, help="the study folder to create")
    p.add_argument("--protocol", required=True, help="protocol YAML file")
    p.add_argument("--participants", type=int_between(1, MAX_PARTICIPANTS), required=True,
                   help=f"how many participants (1 to {MAX_PARTICIPANTS})")
    p.add_argument("--prefix", default="P", help="id prefix (default P: P01, P02, ...)")
    p.add_argument("--design", choices=("williams", "latin", "shuffled"), default="williams",
                   help="williams (default): balanced for position and carry-over; latin: "
                   "cyclic Latin square; shuffled: each participant's own seeded shuffle")
    p.add_argument("--seed", type=int, default=None,
                   help="williams/latin: relabel the controllers at random with this seed; "
                   "shuffled: the base seed of the shuffles")
    p = sub.add_parser("status", help="one row per participant, overall progress, next step")
    p.add_argument("dir", type=Path, help=DIR_HELP)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p = sub.add_parser("next", help="run (or resume) the next participant in their order",
                       description="Run the next participant who has not finished, in their "
                       "frozen order, with everything `run` does (checklist, panel, x); an "
                       "interrupted session is resumed instead.")
    p.add_argument("dir", type=Path, help=DIR_HELP)
    p.add_argument("--hand", help="SoftHand port or URL, e.g. /dev/ttyUSB0")
    p.add_argument("--sensors", help="sensor board port or URL, e.g. /dev/ttyACM0")
    from orchestrator.commands import rig_option

    rig_option.add_argument(p, real=True)
    p.add_argument("--dry-run", action="store_true", help="on the simulated rig instead")
    p.add_argument("--realtime", action="store_true",
                   help="with --dry-run: wall-clock speed, the live panel and the checklist")
    p.add_argument("--participant", help="this participant instead of the next in the roster")
    p.add_argument("--info", action="append", default=[], metavar="ID=VALUE",
                   help="participant information the protocol asks for, as for `run` "
                   "(asked at the terminal if missing)")
    _accept(p)
    add_host_arguments(p, real_rig=True)
    p = sub.add_parser("withdraw", help="mark a participant withdrawn (files are kept)")
    p.add_argument("dir", type=Path, help=DIR_HELP)
    p.add_argument("participant", metavar="ID", help="the participant's id, e.g. P04")
    p.add_argument("--reason", required=True, help="why (goes to the roster, the journal and "
                   "the report)")
    p = sub.add_parser("dry-run", help="simulate every remaining participant",
                       description="Simulate every participant still to run (resuming the "
                       "interrupted ones) in N worker processes; the trial files are the same "
                       "whatever N is.")
    p.add_argument("dir", type=Path, help=DIR_HELP)
    p.add_argument("-j", "--jobs", type=int_between(1, MAX_JOBS), default=1,
                   help=f"worker processes, 1 to {MAX_JOBS} (default 1)")
    _accept(p)
    p = sub.add_parser("analyze", help="one report for the whole study (thesis chapter 6)",
                       description="Analyse the completed participants' sessions. After "
                       "--accept-protocol-change the sessions ran two versions of the "
                       "protocol: pick one with --protocol-sha, or pool them with "
                       "--allow-mixed-protocols.")
    p.add_argument("dir", type=Path, help=DIR_HELP)
    p.add_argument("--out", type=Path, default=None, help="output folder (default DIR/analysis)")
    p.add_argument("--pdf", action="store_true", help="also write the figures as PDF")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    from orchestrator.commands.analyze import add_choice_arguments

    add_choice_arguments(p, study=True)
    from orchestrator.commands import study_power

    study_power.configure(sub.add_parser(
        "power", help="probability of finding each effect, by study size, under the simulated "
                      "population (docs/simulation.md)"))


def _accept(p: argparse.ArgumentParser) -> None:
    p.add_argument("--accept-protocol-change", metavar="REASON", default=None,
                   help="continue although the protocol's SHA-256 changed since init; the old "
                   "and new hash and REASON go to the study journal")


def run(args: argparse.Namespace) -> int:
    """Dispatch to the step; StudyError and LaunchError leave with their one-line reason."""
    from orchestrator.commands import loaded_registry
    from orchestrator.run.launch import LaunchError

    if args.study_command == "power":
        from orchestrator.commands import study_power

        return study_power.run(args)
    args.registry = loaded_registry()  # loaded once, passed to every stage below
    step = {"init": _init, "status": _status, "next": _next, "withdraw": _withdraw,
            "dry-run": _dry_run, "analyze": _analyze}[args.study_command]
    try:
        return step(args)
    except (StudyError, LaunchError) as exc:
        print(f"{exc}", file=sys.stderr)
        return exc.exit_code


def _init(args: argparse.Namespace) -> int:
    from orchestrator.study.design import balance_warning
    from orchestrator.study.plan import create_study

    study = create_study(args.dir, args.protocol, args.participants, prefix=args.prefix,
                         design=args.design, seed=args.seed, registry=args.registry)
    print(f"study {study.path}: {len(study.participants)} participants, {study.design} design, "
          f"{study.trials_per_participant} trials each; roster {study.file}")
    warning = balance_warning(study.design, len(study.controllers), len(study.participants))
    if warning is not None:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"next: handshake study next {study.path} --hand PORT --sensors PORT "
          f"(or: handshake study dry-run {study.path})")
    return ExitCode.OK


def _status(args: argparse.Namespace) -> int:
    from orchestrator.study.roster import load_study
    from orchestrator.study.state import next_step, participant_states

    study = load_study(args.dir)
    states = participant_states(study, args.registry)
    step = next_step(study, states)
    if args.json:
        print(json.dumps({"study": str(study.path), "protocol": study.protocol_file,
                          "protocol_sha256": study.protocol_sha256, "design": study.design,
                          "participants": [s.to_json() for s in states], "next": step}))
        return ExitCode.OK
    from rich.progress_bar import ProgressBar
    from rich.table import Table

    from orchestrator.operator.table_console import table_console

    console = table_console()
    table = Table(title=f"Study {study.path} ({study.protocol_name}, {study.design})")
    for col in ("id", "status", "sessions", "trials", "q0", "started (UTC)", "ended (UTC)"):
        table.add_column(col)
    colour = {"completed": "green", "aborted": "yellow", "running": "cyan",
              "withdrawn": "magenta", "missing data": "red"}
    for s in states:
        status = s.status + (f": {s.note}" if s.note else "")
        table.add_row(s.id, f"[{colour.get(s.status, 'white')}]{status}[/]",
                      "\n".join(x.path.name for x in s.sessions) or "-",
                      f"{s.trials_done}/{s.trials_total}", "-" if s.q0 is None else str(s.q0),
                      _short(s.started_utc), _short(s.ended_utc))
    console.print(table)
    active = [s for s in states if s.status != "withdrawn"]
    done = sum(s.trials_done if s.status != "missing data" else 0 for s in active)
    total = sum(s.trials_total for s in active) or 1
    n_done = sum(s.status == "completed" for s in active)
    grid = Table.grid(padding=(0, 1))
    grid.add_row(ProgressBar(total=total, completed=done, width=40),
                 f"{n_done}/{len(active)} participants completed, {done}/{total} trials"
                 + (f"; {len(states) - len(active)} withdrawn" if len(active) < len(states)
                    else ""))
    console.print(grid)
    console.print(step, soft_wrap=True)
    return ExitCode.OK


def _short(utc: str | None) -> str:
    return "-" if not utc else utc.replace("T", " ")[:19]


def _withdraw(args: argparse.Namespace) -> int:
    from orchestrator.study.lock import StudyLock
    from orchestrator.study.roster import load_study, utc_now

    study = load_study(args.dir)
    p = study.participant(args.participant)
    if not args.reason.strip():
        raise StudyError("--reason must say why the participant is withdrawn")
    if p.status == "withdrawn":
        raise StudyError(f"{p.id} was already withdrawn ({p.withdrawn_reason})")
    with StudyLock(study, "study withdraw"):
        p.status, p.withdrawn_reason, p.withdrawn_utc = "withdrawn", args.reason, utc_now()
        study.save()
        study.journal("withdrawn", participant=p.id, reason=args.reason)
    print(f"{p.id} withdrawn: {args.reason}; every file is kept and the analysis leaves "
          "them out")
    return ExitCode.OK


def _checked(study: Any, args: argparse.Namespace) -> Any:
    """The protocol, after the hash check (recording an accepted change)."""
    from orchestrator.study.plan import accept_protocol_change, checked_protocol

    protocol = checked_protocol(study, args.accept_protocol_change, args.registry)
    if args.accept_protocol_change:
        accept_protocol_change(study, protocol, args.accept_protocol_change)
    return protocol


def _next(args: argparse.Namespace) -> int:
    from orchestrator.study.lock import StudyLock
    from orchestrator.study.roster import load_study
    from orchestrator.study.state import next_participant, participant_states

    if not args.dry_run and not (args.hand and args.sensors) and not args.rig:
        raise StudyError("study next needs the rig's ports (--rig FILE, or --hand PORT "
                         "--sensors PORT; `handshake ports` lists them) or --dry-run")
    if args.dry_run and (args.hand or args.sensors):
        raise StudyError("--dry-run runs on the simulated rig: leave out --hand/--sensors")
    if args.realtime and not args.dry_run:
        raise StudyError("--realtime paces a dry run; a run on the rig is always real time")
    study = load_study(args.dir)
    if args.participant:
        study.participant(args.participant)  # unknown id: refused here
    from orchestrator.study.plan import checked_protocol

    # refuse before taking the lock
    checked_protocol(study, args.accept_protocol_change, args.registry)
    with StudyLock(study, "study next"):
        _checked(study, args)
        states = participant_states(study, args.registry, holding_lock=True)
        state: ParticipantState | None
        if args.participant:
            state = next(s for s in states if s.id == args.participant)
            if state.status in ("completed", "withdrawn"):
                raise StudyError(f"{state.id} is {state.status}; nothing to run")
            if state.status == "missing data":
                state.resume = None  # record them again, in a new session
        else:
            state = next_participant(states)
            if state is None:
                from orchestrator.study.state import next_step

                print(next_step(study, states))
                return ExitCode.OK
        return _run_one(study, state, args)


def _run_one(study: Any, state: Any, args: argparse.Namespace) -> int:
    from orchestrator.commands.options import check_host
    from orchestrator.doctor import preflight
    from orchestrator.run.launch import report
    from orchestrator.study.sessions import (
        journal_not_started,
        journal_start,
        prepare,
        relative,
        run_next_simulated,
    )

    protocol_file = state.resume / "protocol.yaml" if state.resume else study.protocol_file
    if args.dry_run:
        # --rt, --lock-memory (the protocol's realtime: with --realtime) as `dry-run` takes
        # them: a refusal is exit 2 here, before any session folder is made
        check_host(args, protocol_file, real_rig=False, registry=args.registry)
        ran = run_next_simulated(study, state, quiet=False, realtime=args.realtime,
                                 realtime_plan=args.realtime_plan)
        if ran.status != "completed":
            print(f"{state.id}: run {ran.status}: {ran.reason}; every file is kept; "
                  f"`handshake study next {study.path}` resumes it", file=sys.stderr)
        print(study.path / ran.session, flush=True)
        return ran.exit_code
    from orchestrator.commands.run import _info, run_on_rig
    from orchestrator.control.clock import MonotonicClock

    clock = MonotonicClock()
    # the real-time permission and the doctor, as `run` does: exit 2 before any port opens
    check = check_host(args, protocol_file, real_rig=True, registry=args.registry)
    args.protocol = str(protocol_file)
    info = _info(args, args.registry) if state.resume is None else None
    from orchestrator.commands.rig_option import cli_values, rig_of

    prepared = prepare(study, state, clock, "run", info=info, rig=rig_of(args, real=True),
                       cli=cli_values(args), registry=args.registry)
    preflight.record(check, prepared.session)
    session = relative(study, prepared.session.path)
    journal_start(study, state, session, "run")
    args.sessions = study.sessions_root
    try:
        outcome = run_on_rig(prepared, clock, args)
    except BaseException as exc:  # ports or checklist refused: the participant is still to run
        journal_not_started(study, state, session, "run", exc)
        raise
    study.journal("session_ended", participant=state.id, session=session,
                  status=outcome.status, reason=outcome.reason, exit_code=outcome.exit_code,
                  mode="run")
    report(outcome)
    return outcome.exit_code


def _dry_run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    from orchestrator.study.lock import StudyLock
    from orchestrator.study.plan import checked_protocol
    from orchestrator.study.pool import dry_run_study, remaining
    from orchestrator.study.roster import load_study
    from orchestrator.study.state import next_step, participant_states

    study = load_study(args.dir)
    checked_protocol(study, args.accept_protocol_change, args.registry)
    with StudyLock(study, f"study dry-run -j {args.jobs}"):
        _checked(study, args)
        states = participant_states(study, args.registry, holding_lock=True)
        todo = remaining(states)
        if not todo:
            print(next_step(study, states))
            return ExitCode.OK
        console = Console(stderr=True)
        with Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                      MofNCompleteColumn(), TextColumn("trials"), TimeElapsedColumn(),
                      console=console, disable=not console.is_terminal) as progress:
            result = dry_run_study(study, todo, args.jobs, progress=progress)
    for pid, why in result.errors.items():
        print(f"{pid}: {why}", file=sys.stderr)
    bad = [r for r in result.ran if r.status != "completed"]
    for r in bad:
        print(f"{r.participant}: {r.status}: {r.reason}", file=sys.stderr)
    print(f"{len(result.ran) - len(bad)}/{len(todo)} participants completed in "
          f"{result.wall_s:.1f} s wall with -j {args.jobs} ({result.sim_s:.0f} s simulated)")
    print(next_step(study, participant_states(study, args.registry)))
    if result.interrupted:
        return ExitCode.INTERRUPTED
    return ExitCode.FAILED if bad or result.errors else ExitCode.OK


def _analyze(args: argparse.Namespace) -> int:
    from orchestrator.commands.analyze import choice_options
    from orchestrator.study.report import analyse_study

    return analyse_study(args.dir, out=args.out, pdf=args.pdf, as_json=args.json,
                         options=choice_options(args), reg=args.registry)
