"""``handshake export SESSION... --to mcap [--out FILE]``: sessions for other tools.

One MCAP file per session (``<session>/<folder name>.mcap`` unless ``--out`` names it, with
one session only): the trial rows on ``/sensors`` and ``/hand``, the journal on ``/events``,
the manifest as metadata and the protocol as an attachment. Foxglove opens it as it is
(docs/lab-integration.md). An existing file is never overwritten.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from orchestrator.exit_codes import ExitCode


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
    """Export each session; the written paths are printed, one a line."""
    from orchestrator.lab.export_mcap import ExportError, export_session, load_mcap_writer

    if args.out is not None and len(args.sessions) != 1:
        print(f"--out names one file but {len(args.sessions)} sessions were given; drop --out "
              "to write one file per session", file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:
        load_mcap_writer()
    except ExportError as exc:
        print(exc, file=sys.stderr)
        return ExitCode.BAD_INPUT
    for session in args.sessions:
        out = args.out or session / f"{session.resolve().name}.mcap"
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
