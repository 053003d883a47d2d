"""An XDF recording cut by trial: the session's markers say where each trial and handshake
began and ended on the LSL clock, and every other stream of the file (EMG, motion capture,
eye tracking, other markers) is cut at those instants.

Pure: streams in (as ``pyxdf.load_xdf`` returns them), trials and segments out. Reading the
file and writing the CSVs and figures is ``orchestrator.lab.xdf_files``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

KINDS = ("sensors", "hand", "markers")


class XdfError(Exception):
    """A recording that cannot be cut for a session; the message says what and where."""


@dataclass
class Attempt:
    """One attempt at a trial, on the LSL clock of the recording."""

    trial: int
    controller: str | None
    phase: str | None
    start: float
    end: float
    completed: bool
    lsl_offset_s: float  # session_t = lsl time - this (the offset of the attempt's run part)
    handshakes: list[tuple[int, float, float]] = field(default_factory=list)  # n, start, end

    @property
    def name(self) -> str:
        return f"trial-{self.trial:03d}"


@dataclass
class Stream:
    """A stream of the recording: name, source id, channel labels, samples and stamps."""

    name: str
    source_id: str
    labels: list[str]
    stamps: np.ndarray
    samples: Any  # numpy array (numeric) or list of lists (strings)

    @property
    def numeric(self) -> bool:
        return isinstance(self.samples, np.ndarray) and self.samples.dtype.kind in "fiu"


def streams_of(loaded: list[dict[str, Any]]) -> list[Stream]:
    """The streams of ``pyxdf.load_xdf``'s first result, with their channel labels."""
    out = []
    for s in loaded:
        info = s["info"]
        count = int(_first(info.get("channel_count"), "0") or 0)
        samples = s["time_series"]
        out.append(Stream(name=_first(info.get("name"), "?"),
                          source_id=_first(info.get("source_id"), ""),
                          labels=_labels(info, count),
                          stamps=np.asarray(s["time_stamps"], dtype=np.float64),
                          samples=samples))
    return out


def session_streams(streams: list[Stream], session_id: str) -> dict[str, Stream]:
    """The session's own streams by kind (``sensors``, ``hand``, ``markers``), found by their
    source id ``handshake:<session id>:<kind>``."""
    own = {}
    for s in streams:
        for kind in KINDS:
            if s.source_id == f"handshake:{session_id}:{kind}":
                own[kind] = s
    if "markers" not in own:
        seen = ", ".join(f"{s.name} ({s.source_id})" for s in streams) or "none"
        raise XdfError(f"no marker stream of session {session_id} (source id "
                       f"handshake:{session_id}:markers) in the recording; its streams: {seen}"
                       " (give the session recorded in it, or record the session's "
                       "<prefix>-markers stream with LabRecorder)")
    return own


def others(streams: list[Stream]) -> list[Stream]:
    """The streams not published by any handshake session: the lab's own."""
    return [s for s in streams if not s.source_id.startswith("handshake:")]


def attempts(markers: Stream) -> list[Attempt]:
    """Every attempt at a trial, in order, from the session's markers. An attempt cut short
    without its ``trial_ended`` (a crash) ends at the next marker of the run's end."""
    out: list[Attempt] = []
    open_: Attempt | None = None
    offset = 0.0
    for ts, sample in zip(markers.stamps, markers.samples, strict=True):
        try:
            m = json.loads(sample[0])
        except (ValueError, TypeError, IndexError):
            continue
        event = m.get("event")
        if event == "lsl_started":
            offset = float(m.get("lsl_offset_s", 0.0))
        if event == "trial_started":
            open_ = Attempt(int(m["trial"]), m.get("controller"), m.get("phase"), float(ts),
                            float(ts), False, offset)
            out.append(open_)
        elif open_ is not None and event == "handshake_started":
            open_.handshakes.append((int(m.get("n", len(open_.handshakes) + 1)), float(ts),
                                     float("inf")))
        elif open_ is not None and event == "handshake_ended" and open_.handshakes:
            n, start, _ = open_.handshakes[-1]
            open_.handshakes[-1] = (n, start, float(ts))
        elif open_ is not None and event in ("trial_ended", "run_ended", "lsl_closed"):
            open_.end = float(ts)
            open_.completed = event == "trial_ended" and bool(m.get("completed"))
            open_.handshakes = [(n, a, min(b, open_.end)) for n, a, b in open_.handshakes]
            open_ = None
    if open_ is not None:  # the recording stopped inside a trial
        open_.end = float(markers.stamps[-1])
    return out


def kept(all_attempts: list[Attempt]) -> list[Attempt]:
    """The attempts to cut: all but the aborted attempts of trials done again later."""
    last = {a.trial: i for i, a in enumerate(all_attempts)}
    return [a for i, a in enumerate(all_attempts) if a.completed or last[a.trial] == i]


def cut(stream: Stream, attempt: Attempt) -> tuple[np.ndarray, Any]:
    """The indices of ``stream``'s samples stamped inside the attempt (start and end
    included), and those samples."""
    lo = int(np.searchsorted(stream.stamps, attempt.start, side="left"))
    hi = int(np.searchsorted(stream.stamps, attempt.end, side="right"))
    idx = np.arange(lo, hi)
    return idx, stream.samples[lo:hi]


def handshake_of(stamps: np.ndarray, attempt: Attempt) -> list[int | None]:
    """For each stamp, the number of the handshake it falls in (None between them)."""
    out: list[int | None] = [None] * len(stamps)
    for n, start, end in attempt.handshakes:
        lo = int(np.searchsorted(stamps, start, side="left"))
        hi = int(np.searchsorted(stamps, end, side="right"))
        for i in range(lo, hi):
            out[i] = n
    return out


def _first(value: Any, default: str) -> str:
    if isinstance(value, list):
        return str(value[0]) if value else default
    return default if value is None else str(value)


def _labels(info: dict[str, Any], count: int) -> list[str]:
    try:
        chans = info["desc"][0]["channels"][0]["channel"]
        labels = [_first(c.get("label"), "") for c in chans]
    except (KeyError, IndexError, TypeError):
        labels = []
    if len(labels) != count or not all(labels):
        labels = [f"ch{k + 1}" for k in range(count)]
    return labels
