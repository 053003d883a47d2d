"""From paths on the command line to a list of trials with their metadata.

A PATH may be a session folder (has ``manifest.json``), a folder holding session folders,
a folder of original-rig recordings (``<controller>/id_<participant>_n<k>.csv``), or single
trial CSVs. One call analyses one format; mixing them is an error naming both files.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import re
import sys
import warnings
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orchestrator.analysis import readers
from orchestrator.analysis.errors import AnalysisInputError

LEGACY_RATE_HZ = 1000.0
LEGACY_NAME = re.compile(r"^id_(?P<participant>.+)_n(?P<rep>\d+)\.csv$")
TRIAL_NAME = re.compile(r"^(?P<index>\d+)-(?P<rest>.+)\.csv$")
KINDS = ("calibrate_q0", "step", "pseudorandom", "delay_preference", "fsr_calibration",
         "user_study")


@dataclass
class Trial:
    """One recording: F_h and contact per sample, plus what it was (who, which controller)."""

    path: Path
    source: str  # readers.SESSION or readers.LEGACY
    participant: str
    kind: str  # one of KINDS, or "" when unknown
    controller: str
    index: int
    F_h: np.ndarray
    contact: np.ndarray  # bool
    rate_hz: float
    t: np.ndarray | None = None  # seconds; None for legacy files (1 kHz, no time stamps)
    q_ref: np.ndarray | None = None
    q0: float | None = None
    columns: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class Session:
    """A session folder's manifest and journal."""

    path: Path
    manifest: dict
    journal: list[dict]

    @property
    def participant(self) -> str:
        return str(self.manifest.get("participant", self.path.parent.name))


@dataclass
class Dataset:
    """Everything one ``analyze`` call reads."""

    source: str
    trials: list[Trial]
    sessions: list[Session]
    responses: list[readers.Response]


def _q0(manifest: dict) -> float | None:
    value = manifest.get("q0")
    if isinstance(value, dict):  # tolerate {"value": ..} or {"q0": ..}
        value = value.get("value", value.get("q0"))
    return float(value) if isinstance(value, int | float) else None


def _kind(text: str) -> str:
    from orchestrator.registry import registry  # every kind, plug-ins' too

    for k in sorted(registry().kinds(), key=len, reverse=True):  # longest first: a prefix
        if text == k or text.startswith(k):
            return k
    return ""


def legacy_trial(path: Path, data: bytes | None = None) -> Trial:
    """An original-rig file: F_h = FSR1 + FSR2, all-zero rows separate handshakes."""
    cols = readers.read_legacy(path, data)
    # A separator row is all zero (no in-contact row can have FSR1..3 all zero, 2.1, but the
    # documented rule is tested in full)
    contact = cols["FSR1"] != 0
    for name in ("FSR2", "FSR3", "q_ref", "current"):
        contact |= cols[name] != 0
    m = LEGACY_NAME.match(path.name)
    participant = m["participant"] if m else path.stem
    index = int(m["rep"]) if m else 0
    folder = path.parent.name
    controller = f"C{folder}" if folder.isdigit() else folder
    return Trial(path, readers.LEGACY, participant, "user_study", controller, index,
                 cols["FSR1"] + cols["FSR2"], contact, LEGACY_RATE_HZ)


def session_trial(path: Path, session: Session | None, data: bytes | None = None) -> Trial:
    """A session trial CSV, its kind and controller from the row, the schedule or the name."""
    table = readers.read_session_trial(path, data)
    cols = table.columns
    m = TRIAL_NAME.match(path.name)
    index = int(m["index"]) if m else -1
    trial_text = table.strings.get("trial", "")
    if trial_text.isdigit():
        index = int(trial_text)
    entry: dict = {}
    manifest = session.manifest if session else {}
    for e in manifest.get("schedule", []) or []:
        if isinstance(e, dict) and e.get("index") == index:
            entry = e
            break
    kind = _kind(str(entry.get("kind", ""))) or _kind(table.strings.get("phase", ""))
    if not kind and m:
        kind = _kind(m["rest"])
    controller = table.strings.get("controller", "") or str(entry.get("controller", "") or "")
    t = cols["t"]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.01
    participant = session.participant if session else table.strings.get("participant", "")
    return Trial(path, readers.SESSION, participant or path.parent.name, kind, controller, index,
                 cols["F_h"], cols["contact"] > 0.5, 1.0 / dt if dt > 0 else 100.0, t=t,
                 q_ref=cols["q_ref"], q0=_q0(manifest), columns=cols)


def _legacy_with_warnings(path: Path) -> tuple[Trial, list[str]]:
    """``legacy_trial`` returning its warnings, so they survive a worker process."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        trial = legacy_trial(path)
    return trial, [str(w.message) for w in caught]


#: below this many files a worker pool costs more than it saves
POOL_MIN_FILES = 32


def _legacy_pool(n_files: int) -> ProcessPoolExecutor | contextlib.nullcontext:
    """A worker pool for many original-rig files (np.loadtxt holds the GIL, so threads would
    not help), or a null context when the files are few or there is one core."""
    cores = os.cpu_count() or 1
    # workers only pay when a core is idle; on a busy machine they just add pickling
    idle = cores - os.getloadavg()[0] if hasattr(os, "getloadavg") else cores
    if (n_files < POOL_MIN_FILES or cores < 2 or idle < 1.0
            or "fork" not in mp.get_all_start_methods()):
        return contextlib.nullcontext()
    return ProcessPoolExecutor(min(cores, 4), mp_context=mp.get_context("fork"))


def _session_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.glob("*.csv") if TRIAL_NAME.match(p.name))


# Files a session folder or participant folder holds beside the recordings.
SIDE_FILES = frozenset({"q0.json", "journal.jsonl", "protocol.yaml"})


def discover(
    paths: Iterable[Path],
) -> tuple[list[tuple[Path, Path | None]], list[Path], list[Path]]:
    """(trial file, its session folder or None) pairs, the responses.csv files, the sessions."""
    files: list[tuple[Path, Path | None]] = []
    responses: list[Path] = []
    folders: list[Path] = []
    for p in map(Path, paths):
        if not p.exists():
            raise AnalysisInputError(p, None, "no such file or folder")
        if p.is_file() and p.name in SIDE_FILES:
            continue  # our own non-recording files, e.g. from a glob like sessions/P01/*
        if p.is_file() and p.name == "manifest.json":
            p = p.parent  # the whole session it describes
        if p.is_file():
            if p.name == "responses.csv":
                responses.append(p)
            else:
                folder = p.parent if (p.parent / "manifest.json").exists() else None
                files.append((p, folder))
                if folder is not None:
                    folders.append(folder)
            continue
        manifests = sorted(p.rglob("manifest.json"))
        for man in manifests:
            folders.append(man.parent)
            files.extend((f, man.parent) for f in _session_files(man.parent))
            if (man.parent / "responses.csv").exists():
                responses.append(man.parent / "responses.csv")
        legacy = sorted(f for f in p.rglob("id_*_n*.csv") if LEGACY_NAME.match(f.name))
        files.extend((f, None) for f in legacy)
        if not manifests and not legacy:
            files.extend((f, None) for f in sorted(p.glob("*.csv")) if f.name != "responses.csv")
            if (p / "responses.csv").exists():
                responses.append(p / "responses.csv")
    return files, responses, list(dict.fromkeys(folders))


def load(paths: Iterable[Path], fmt: str = "auto",
         progress: Callable[[Iterable, int], Iterable] | None = None) -> Dataset:
    """Read every trial under ``paths``; ``fmt`` is auto, session or legacy-ros."""
    paths = list(paths)
    files, response_files, folders = discover(paths)
    if not files and not response_files:
        raise AnalysisInputError(Path(", ".join(map(str, paths))), None, "no recordings found")
    sessions: dict[Path, Session] = {}

    def session_of(folder: Path) -> Session:
        if folder not in sessions:
            journal = folder / "journal.jsonl"
            sessions[folder] = Session(
                folder, readers.read_manifest(folder / "manifest.json"),
                readers.read_journal(journal) if journal.exists() else [],
            )
        return sessions[folder]

    first: tuple[Path, str] | None = None
    for path, _ in files:  # formats first: a mixed call fails before any parsing
        with path.open("rb") as fh:
            head = fh.read(4096)
        found = readers.sniff_format(path, head)
        if fmt != "auto" and found != fmt:
            raise AnalysisInputError(path, 1, f"is a {found} file, but --format {fmt} was given")
        if first is None:
            first = (path, found)
        elif found != first[1]:
            raise AnalysisInputError(
                path, 1, f"mixed formats in one call: this is {found}, but {first[0]} is "
                f"{first[1]}; analyse them separately"
            )
    wrap = progress or (lambda it, total: it)
    trials: list[Trial] = []
    if first is not None and first[1] == readers.LEGACY:
        paths_ = [p for p, _ in files]
        with _legacy_pool(len(paths_)) as pool:
            # pool.map submits (forks) at once, before a progress thread starts
            results = (pool.map(_legacy_with_warnings, paths_, chunksize=4) if pool
                       else map(_legacy_with_warnings, paths_))
            for trial, caught in wrap(results, len(paths_)):
                for message in caught:
                    warnings.warn(message, readers.TornRowWarning, stacklevel=2)
                trials.append(trial)
    else:
        for path, folder in wrap(files, len(files)):
            session = session_of(folder) if folder is not None else None
            trials.append(session_trial(path, session))
    for folder in folders:
        session_of(folder)
    responses = [r for f in response_files for r in readers.read_responses(f)]
    source = first[1] if first else readers.SESSION
    return Dataset(source, trials, list(sessions.values()), responses)


def rich_progress(description: str = "reading recordings") -> Callable[[Iterable, int],
                                                                      Iterable]:
    """A progress wrapper: a rich bar on a terminal's stderr, nothing otherwise."""
    def wrap(items: Iterable, total: int) -> Iterable:
        if not sys.stderr.isatty() or total < 2:
            yield from items
            return
        from rich.console import Console
        from rich.progress import track

        yield from track(items, total=total, description=description,
                         console=Console(stderr=True), transient=True)
    return wrap
