"""``handshake export SESSION... --to mcap [--out FILE]``: sessions for other tools.

One MCAP file per session (``<session>/<folder name>.mcap`` unless ``--out`` names it, with
one session only): the trial rows on ``/sensors`` and ``/hand``, the journal on ``/events``
(as ``foxglove.Log``) and ``/journal``, the manifest as metadata and the protocol as an
attachment. Foxglove opens it as it is (docs/lab-integration.md). Every argument is checked
before anything is written; paths that are not sessions (``sessions/P07/*`` holds
``q0.json``) are skipped with a note. An existing file is never overwritten.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from orchestrator.core.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the export options."""
    parser.add_argument("sessions", nargs="+", type=Path, metavar="SESSION",
                        help="session folders (sessions/<participant>/<UTC>-<protocol>)")
    parser.add_argument("--to", choices=("mcap",), required=True,
                        help="the format: mcap (Foxglove; needs pip install "
                             "'handshake-orchestrator[mcap]')")
    parser.add_argument("--out", type=Path, default=None,
                        help="the output file (one SESSION only; default "
                             "SESSION/<folder name>.mcap)")


def run(args: argparse.Namespace) -> ExitCode:
    """Check every argument, then export each session; the written paths are printed, one a
    line. Nothing is written unless every session can be."""
    from orchestrator.lab.export_mcap import ExportError, export_session, load_mcap_writer

    try:
        load_mcap_writer()
    except ExportError as exc:
        print(exc, file=sys.stderr)
        return ExitCode.BAD_INPUT
    plan, notes, problems = plan_exports(args.sessions, args.out)
    for line in notes + problems:
        print(line, file=sys.stderr)
    if problems:
        print("nothing was exported", file=sys.stderr)
        return ExitCode.BAD_INPUT
    for session, out in plan:
        try:
            summary = _export(session, out, export_session)
        except ExportError as exc:
            print(exc, file=sys.stderr)
            return ExitCode.BAD_INPUT
        except OSError as exc:
            print(f"{out}: cannot write: {exc.strerror or exc}", file=sys.stderr)
            return ExitCode.FAILED
        print(f"{summary.rows} rows, {summary.events} events", file=sys.stderr)
        print(summary.path, flush=True)
    return ExitCode.OK


def plan_exports(paths: list[Path], out: Path | None
                 ) -> tuple[list[tuple[Path, Path]], list[str], list[str]]:
    """(session, output file) pairs, notes on what was skipped (a path that is not a session,
    such as a participant's ``q0.json`` from ``sessions/P07/*``), and the problems that stop
    the export before anything is written, one line each."""
    from orchestrator.lab.export_mcap import ExportError, is_session, read_manifest

    sessions: list[Path] = []
    notes: list[str] = []
    problems: list[str] = []
    for path in paths:
        if not path.exists():
            problems.append(f"{path}: no such file or folder")
        elif not is_session(path):
            inside = path.is_dir() and any(is_session(p) for p in path.iterdir())
            hint = f"; its sessions are {path}/*" if inside else ""
            notes.append(f"{path}: skipped, not a session folder (no manifest.json){hint}")
        elif path.resolve() not in {s.resolve() for s in sessions}:
            try:
                read_manifest(path)
            except ExportError as exc:
                problems.append(str(exc))
                continue
            sessions.append(path)
    if not sessions and not problems:
        problems.append(f"no session folder among the {len(paths)} path(s) given; a session "
                        "folder holds manifest.json (sessions/<participant>/<UTC>-<protocol>)")
    if out is not None and len(sessions) > 1:
        problems.append(f"--out names one file but {len(sessions)} sessions were given; drop "
                        "--out to write one file per session")
    plan = [(s, out or s / f"{s.resolve().name}.mcap") for s in sessions]
    for _session, target in plan:
        if target.exists():
            problems.append(f"{target}: exists; remove it or choose another --out")
        elif not target.parent.is_dir():
            problems.append(f"{target}: its folder {target.parent} does not exist")
    return plan, notes, problems


def _export(session: Path, out: Path, export_session: Any) -> Any:
    """Export with a progress bar over the rows when stderr is a terminal."""
    from rich.console import Console
    from rich.progress import Progress

    console = Console(stderr=True)
    if not console.is_terminal:
        return export_session(session, out)
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task(f"export {session.name}", total=None)
        return export_session(session, out, progress=lambda n: bar.advance(task, n))
