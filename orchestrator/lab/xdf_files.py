"""``handshake xdf``'s files: the recording read with pyxdf, one CSV per stream per trial,
one figure per trial, and ``segments.csv`` listing them.

A segment's rows are the stream's samples stamped inside the trial, with the trial, its
controller, whether it completed, the handshake (if any) each sample falls in, the sample's
LSL time (as pyxdf gives it) and the same instant on the session's clock (the trial CSVs'
``t``).
"""

from __future__ import annotations

import csv
import logging
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.lab.xdf_trials import (
    Attempt,
    Stream,
    XdfError,
    attempts,
    cut,
    handshake_of,
    kept,
    others,
    session_streams,
    streams_of,
)

PIP_HINT = "pip install 'handshake-orchestrator[xdf]'  (in a checkout: pip install pyxdf)"
FIX_RECORDING = "give the .xdf file LabRecorder wrote"


@dataclass
class Written:
    """What was written for one session."""

    folder: Path
    trials: int
    skipped: int  # aborted attempts of trials that were done again
    files: list[Path]


def load_pyxdf() -> Any:
    """The ``pyxdf`` module, or XdfError naming the ``pip install``."""
    try:
        import pyxdf
    except ImportError:
        raise XdfError(f"reading XDF needs the xdf extra; install it with: {PIP_HINT}") from None
    return pyxdf


@dataclass
class Recording:
    """The streams of an XDF file, and what pyxdf said of a damaged part (None if nothing)."""

    streams: list[Stream]
    damage: str | None


def read(path: Path, *, dejitter: bool = False) -> Recording:
    """The recording's streams. Clocks are synchronised (pyxdf's default); time stamps are
    kept as recorded unless ``dejitter`` (pyxdf then re-grids regular streams). pyxdf's log
    lines (a traceback among them, for a damaged chunk) are kept off the terminal: the first
    error is ``damage``."""
    pyxdf = load_pyxdf()
    if not path.exists():
        raise XdfError(f"{path}: no such file ({FIX_RECORDING})")
    if path.is_dir():
        raise XdfError(f"{path}: a folder, not an XDF file ({FIX_RECORDING})")
    told = _Told()
    log = logging.getLogger("pyxdf")
    saved = log.propagate
    log.addHandler(told)
    log.propagate = False
    try:
        loaded, _header = pyxdf.load_xdf(str(path), dejitter_timestamps=dejitter)
    except Exception as exc:  # noqa: BLE001 - a damaged or foreign file: say which
        raise XdfError(f"{path}: not a readable XDF file ({type(exc).__name__}: {exc}; "
                       f"{FIX_RECORDING})") from None
    finally:
        log.removeHandler(told)
        log.propagate = saved
    if not loaded:
        raise XdfError(f"{path}: not a readable XDF file (no stream in it"
                       f"{'' if told.first is None else '; ' + told.first}; {FIX_RECORDING})")
    return Recording(streams_of(loaded), told.first)


class _Told(logging.Handler):
    """Keeps the first error pyxdf logs (it logs and reads on past a damaged chunk)."""

    def __init__(self) -> None:
        super().__init__(logging.ERROR)
        self.first: str | None = None

    def emit(self, record: logging.LogRecord) -> None:
        if self.first is None:
            self.first = f"pyxdf: {record.getMessage()}"


def session_id(session: Path) -> str:
    """``<participant>/<folder>``, as the session's source ids carry it."""
    path = Path(session).resolve()
    return f"{path.parent.name}/{path.name}"


def session_attempts(streams: list[Stream], session: Path
                     ) -> tuple[dict[str, Stream], list[Attempt]]:
    """The session's own streams by kind and every attempt at a trial its markers hold, or
    XdfError saying what the recording lacks (checked for every session before any is
    written)."""
    own = session_streams(streams, session_id(session))
    every = attempts(own["markers"])
    if not every:
        raise XdfError(f"session {session_id(session)}: its markers in the recording hold no "
                       "trial_started (was LabRecorder recording while its trials ran?)")
    return own, every


def write_session(streams: list[Stream], session: Path, out: Path,
                  plot: Callable[[Path, Attempt, Stream | None, list[Stream]], None] | None
                  ) -> Written:
    """The session's trials cut out of ``streams`` into ``out`` (created)."""
    own, every = session_attempts(streams, session)
    chosen = kept(every)
    lab = others(streams)
    out.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    index: list[dict[str, Any]] = []
    for attempt in chosen:
        for stream in [*(own[k] for k in ("sensors", "hand") if k in own), *lab]:
            path = out / f"{attempt.name}_{_safe(stream.name)}.csv"
            rows = _write_segment(path, stream, attempt)
            files.append(path)
            index.append({"trial": attempt.trial, "controller": attempt.controller or "",
                          "completed": attempt.completed, "stream": stream.name,
                          "source_id": stream.source_id, "samples": rows,
                          "start_lsl": f"{attempt.start:.6f}", "end_lsl": f"{attempt.end:.6f}",
                          "file": path.name})
        if plot is not None:
            figure = out / f"{attempt.name}.png"
            plot(figure, attempt, own.get("sensors"), lab)
            files.append(figure)
    _write_index(out / "segments.csv", index)
    return Written(out, len(chosen), len(every) - len(chosen), files)


def _write_segment(path: Path, stream: Stream, attempt: Attempt) -> int:
    idx, samples = cut(stream, attempt)
    stamps = stream.stamps[idx]
    shakes = handshake_of(stamps, attempt)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["trial", "controller", "completed", "handshake", "lsl_time", "session_t",
                    *stream.labels])
        head = [attempt.trial, attempt.controller or "", attempt.completed]
        for k, ts in enumerate(stamps):
            row = samples[k]
            values = row.tolist() if isinstance(row, np.ndarray) else list(row)
            w.writerow([*head, "" if shakes[k] is None else shakes[k], f"{ts:.6f}",
                        f"{ts - attempt.lsl_offset_s:.6f}", *values])
    return len(stamps)


def _write_index(path: Path, rows: list[dict[str, Any]]) -> None:
    fields = ["trial", "controller", "completed", "stream", "source_id", "samples",
              "start_lsl", "end_lsl", "file"]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


def _safe(name: str) -> str:
    """A stream name usable in a file name on every system."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_") or "stream"
