"""``handshake xdf RECORDING.xdf SESSION... [--out DIR]``: an XDF recording cut by trial.

LabRecorder's file holds the session's own streams (found by their source ids) and the lab's
(EMG, motion capture, eye tracking, other markers). Each stream is cut at the trials the
session's markers mark: one CSV per stream per trial, one figure per trial, and
``segments.csv`` listing them (docs/lab-integration.md). The aborted attempts of trials done
again are skipped.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from orchestrator.core.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the xdf options."""
    parser.add_argument("recording", type=Path, metavar="RECORDING.xdf",
                        help="the XDF file LabRecorder wrote")
    parser.add_argument("sessions", nargs="+", type=Path, metavar="SESSION",
                        help="the session folders recorded in it")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="where the segments go (default SESSION/xdf-<recording name>; "
                             "with several sessions, one sub-folder each)")
    parser.add_argument("--dejitter", action="store_true",
                        help="let pyxdf re-grid the regular streams' time stamps (default: "
                             "keep them as recorded)")
    parser.add_argument("--no-plots", action="store_true", help="write the CSVs only")


def run(args: argparse.Namespace) -> ExitCode:
    """Cut the recording for each session; the output folders are printed, one a line."""
    from orchestrator.lab.xdf_files import read, session_attempts, write_session
    from orchestrator.lab.xdf_trials import XdfError

    for session in args.sessions:
        if not (session / "manifest.json").is_file():
            what = ("not a session folder (no manifest.json)" if session.exists()
                    else "no such session folder")
            print(f"{session}: {what}; give the folder a run or dry run printed on its last "
                  "line (sessions/<participant>/<time>-<protocol>)", file=sys.stderr)
            return ExitCode.BAD_INPUT
    try:
        if sys.stderr.isatty():  # a long recording takes a while to read
            print(f"reading {args.recording} ...", file=sys.stderr, flush=True)
        recording = read(args.recording, dejitter=args.dejitter)
    except XdfError as exc:
        print(exc, file=sys.stderr)
        return ExitCode.BAD_INPUT
    damage = "" if recording.damage is None else f" (the file is damaged: {recording.damage})"
    for session in args.sessions:  # every session is in the recording, or nothing is written
        try:
            session_attempts(recording.streams, session)
        except XdfError as exc:
            print(f"{args.recording}: {exc}{damage}", file=sys.stderr)
            return ExitCode.BAD_INPUT
    plot = None
    if not args.no_plots:
        from orchestrator.lab.xdf_plot import plot_trial

        plot = plot_trial
    for session in args.sessions:
        out = _out_for(args, session)
        try:
            written = write_session(recording.streams, session, out, plot)
        except OSError as exc:
            print(f"{out}: cannot write: {exc.strerror or exc}", file=sys.stderr)
            return ExitCode.FAILED
        skipped = f", {written.skipped} aborted attempt(s) skipped" if written.skipped else ""
        print(f"{written.trials} trials, {len(written.files)} files{skipped}{damage}",
              file=sys.stderr)
        print(written.folder, flush=True)
    return ExitCode.OK


def _out_for(args: argparse.Namespace, session: Path) -> Path:
    if args.out is None:
        return session / f"xdf-{args.recording.stem}"
    if len(args.sessions) == 1:
        return Path(args.out)
    return Path(args.out) / session.resolve().name
