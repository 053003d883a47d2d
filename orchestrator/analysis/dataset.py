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

from orchestrator.analysis import legacy, likert, readers, selection, values
from orchestrator.analysis.errors import AnalysisInputError, natural_key
from orchestrator.protocol.registry import Registry, or_installed

LEGACY_RATE_HZ = 1000.0
LEGACY_NAME = legacy.LEGACY_NAME
TRIAL_NAME = re.compile(r"^(?P<index>\d+)-(?P<rest>.+)\.csv$")


@dataclass
class Trial:
    """One recording: F_h and contact per sample, plus what it was (who, which controller)."""

    path: Path
    source: str  # readers.SESSION or readers.LEGACY
    participant: str
    kind: str  # a registered phase kind (plug-ins' too), or "" when unknown
    controller: str
    index: int
    F_h: np.ndarray
    contact: np.ndarray  # bool
    rate_hz: float
    t: np.ndarray | None = None  # seconds; None for legacy files (1 kHz, no time stamps)
    q_ref: np.ndarray | None = None
    q0: float | None = None
    columns: dict[str, np.ndarray] = field(default_factory=dict)
    experiment: str = ""  # of an original-rig tree: one of legacy.EXPERIMENTS
    dropped: dict[str, int] = field(default_factory=dict)  # rows dropped (--keep-going)
    flags: list[str] = field(default_factory=list)  # impossible constant columns
    flagged: dict[str, int] = field(default_factory=dict)  # rows read as recorded, flagged

    @property
    def n_rows(self) -> int:
        return len(self.F_h)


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
    sessions: list[Session]  # the sessions used
    responses: list[readers.Response]
    skipped_sessions: list[tuple[Session, str]] = field(default_factory=list)
    widened: list[str] = field(default_factory=list)  # what widened the session choice
    unreadable: list[tuple[Path, str]] = field(default_factory=list)  # --keep-going skips
    inventory: legacy.Inventory | None = None  # an original-rig tree's experiments
    q0_search_rows: dict[Path, int] = field(default_factory=dict)
    keep_going: bool = False  # skip what cannot be read (files, a kind's report section)
    kinds: Registry | None = None  # the kinds the trials were sorted by (LoadOptions.kinds)


@dataclass
class LoadOptions:
    """How ``load`` reads: format, original-rig controller folders, which sessions."""

    fmt: str = "auto"
    controller_map: dict[str, str] = field(
        default_factory=lambda: dict(legacy.DEFAULT_CONTROLLER_MAP))
    keep_going: bool = False
    include_aborted: bool = False
    allow_mixed_protocols: bool = False
    protocol: str | None = None
    protocol_sha: str | None = None  # a prefix of the protocol's SHA-256: one version
    #: original-rig files read by worker processes: None decides (a pool when there are many
    #: files and a core is idle), 1 reads in this process, n uses n workers
    workers: int | None = None
    #: the phase kinds (a command passes the registry it loaded); left out: the installed
    kinds: Registry | None = None


def _q0(manifest: dict) -> float | None:
    value = manifest.get("q0")
    if isinstance(value, dict):  # tolerate {"value": ..} or {"q0": ..}
        value = value.get("value", value.get("q0"))
    return float(value) if isinstance(value, int | float) else None


def _kind(text: str, kinds: tuple[str, ...]) -> str:
    for k in sorted(kinds, key=len, reverse=True):  # longest first: a prefix
        if text == k or text.startswith(k):
            return k
    return ""


def _checked(path: Path, cols: dict[str, np.ndarray], keep_going: bool, skip: int,
             flag_closures: bool = False
             ) -> tuple[dict[str, np.ndarray], dict[str, int], dict[str, int]]:
    """Refuse (or, with ``keep_going``, drop) rows with impossible values; (columns, rows
    dropped, rows flagged but kept) per reason."""
    verdict = values.check(cols, flag_closures=flag_closures)
    if verdict.keep is None:
        return cols, {}, verdict.flagged
    if not keep_going:
        line = readers.line_of_row(path, verdict.first_row, skip)
        raise AnalysisInputError(path, line, f"{verdict.first_reason}; fix the file or pass "
                                 "--keep-going to drop such rows")
    return {k: v[verdict.keep] for k, v in cols.items()}, verdict.dropped, verdict.flagged


def legacy_trial(path: Path, data: bytes | None = None, *, controller: str | None = None,
                 experiment: str = legacy.TRIALS, keep_going: bool = False,
                 study_kind: str | None = None) -> Trial:
    """An original-rig file: F_h = FSR1 + FSR2, all-zero rows separate handshakes; closures
    outside the hand's range (the rig did not clamp its references) are read as recorded and
    flagged. ``study_kind``: the kind of the user study (left out: the installed registry's)."""
    cols, dropped, flagged = _checked(path, readers.read_legacy(path, data), keep_going, 0,
                                      flag_closures=True)
    # A separator row is all zero (no in-contact row can have FSR1..3 all zero, 2.1, but the
    # documented rule is tested in full)
    contact = cols["FSR1"] != 0
    for name in ("FSR2", "FSR3", "q_ref", "current"):
        contact |= cols[name] != 0
    m = LEGACY_NAME.match(path.name)
    participant = m["participant"] if m else path.stem
    index = int(m["rep"]) if m else 0
    if controller is None:
        folder = path.parent.name
        controller = f"C{folder}" if folder.isdigit() else folder
    # original-rig files are the user study's
    kind = study_kind if study_kind is not None else or_installed(None).kinds("handshakes")[0]
    if experiment != legacy.TRIALS:  # never pooled with the controllers' trials
        kind = controller = ""
    return Trial(path, readers.LEGACY, participant, kind, controller, index,
                 cols["FSR1"] + cols["FSR2"], contact, LEGACY_RATE_HZ, experiment=experiment,
                 dropped=dropped, flags=values.impossible_constants(cols, contact),
                 flagged=flagged)


def _sample_times(cols: dict[str, np.ndarray]) -> np.ndarray:
    """When each row's sensor sample was taken: ``t_sample_s`` (the board's clock on the
    host's) where the file has it in full, else the row's ``t`` (older sessions)."""
    t_sample = cols.get("t_sample_s")
    if t_sample is None or len(t_sample) != len(cols["t"]) or not (
            np.isfinite(t_sample).all() and (np.diff(t_sample) >= 0).all()):
        return cols["t"]
    return t_sample


def session_trial(path: Path, session: Session | None, data: bytes | None = None,
                  keep_going: bool = False, kinds: tuple[str, ...] | None = None) -> Trial:
    """A session trial CSV, its kind and controller from the row, the schedule or the name
    (``kinds``: the kind names to match; left out: the installed registry's)."""
    names = kinds if kinds is not None else or_installed(None).kinds()
    table = readers.read_session_trial(path, data)
    cols, dropped, _flagged = _checked(path, table.columns, keep_going, 1)
    m = TRIAL_NAME.match(path.name)
    index = int(m["index"]) if m else -1
    trial_text = table.strings.get("trial", "")
    if trial_text.isdigit():
        index = int(trial_text)
    entry: dict = {}
    manifest = session.manifest if session else {}
    for e in readers.schedule_trials(manifest):  # the phase's kind, whatever its name
        if e.get("index") == index:
            entry = e
            break
    kind = _kind(str(entry.get("kind", "")), names) or _kind(table.strings.get("phase", ""),
                                                            names)
    if not kind and m:
        kind = _kind(m["rest"], names)
    controller = table.strings.get("controller", "") or str(entry.get("controller", "") or "")
    t = cols["t"]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.01
    t = _sample_times(cols)
    participant = session.participant if session else table.strings.get("participant", "")
    return Trial(path, readers.SESSION, participant or path.parent.name, kind, controller, index,
                 cols["F_h"], cols["contact"] > 0.5, 1.0 / dt if dt > 0 else 100.0, t=t,
                 q_ref=cols["q_ref"], q0=_q0(manifest), columns=cols, dropped=dropped,
                 flags=values.impossible_constants(cols, cols["contact"] > 0.5))


def _legacy_worker(job: tuple[Path, str | None, str, bool, str]
                   ) -> tuple[Trial | None, list[str], AnalysisInputError | None]:
    """``legacy_trial`` returning its warnings and its input error, so that both survive a
    worker process (and one bad file does not stop the others under --keep-going)."""
    path, controller, experiment, keep_going, study_kind = job
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            trial = legacy_trial(path, controller=controller, experiment=experiment,
                                 keep_going=keep_going, study_kind=study_kind)
        except AnalysisInputError as exc:
            return None, [str(w.message) for w in caught], exc
    return trial, [str(w.message) for w in caught], None


#: below this many files a worker pool costs more than it saves
POOL_MIN_FILES = 32


def _busy_cores() -> float:
    """Cores other programs keep busy now: the runnable tasks besides this one (Linux's
    /proc/loadavg), else the 1-minute load average. The average lags by a minute and counts
    this very analysis, so a second run on an idle machine would think a core busy."""
    try:
        with open("/proc/loadavg", encoding="ascii") as f:
            running = int(f.read().split()[3].split("/")[0])
        return float(max(0, running - 1))
    except (OSError, ValueError, IndexError):
        return os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0


def _legacy_pool(n_files: int, workers: int | None = None
                 ) -> ProcessPoolExecutor | contextlib.nullcontext:
    """A worker pool for many original-rig files (np.loadtxt holds the GIL, so threads would
    not help), or a null context when the files are few or there is one core; ``workers``
    (LoadOptions.workers) overrides the choice."""
    if workers == 1 or "fork" not in mp.get_all_start_methods():
        return contextlib.nullcontext()
    if workers is not None:
        return ProcessPoolExecutor(workers, mp_context=mp.get_context("fork"))
    cores = os.cpu_count() or 1
    # workers only pay when a core is idle; on a busy machine they just add pickling
    idle = cores - _busy_cores()
    if n_files < POOL_MIN_FILES or cores < 2 or idle < 1.0:
        return contextlib.nullcontext()
    return ProcessPoolExecutor(min(cores, 4), mp_context=mp.get_context("fork"))


def _session_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.glob("*.csv") if TRIAL_NAME.match(p.name))


def responses_files(folder: Path) -> list[Path]:
    """A folder's questionnaire answers: ``responses-<phase>.csv`` per phase, or the one
    ``responses.csv`` of a session written before answers were kept per phase."""
    return sorted(p for p in folder.glob("responses*.csv")
                  if readers.responses_phase(p) is not None)


# Files a session folder or participant folder holds beside the recordings.
SIDE_FILES = frozenset({"q0.json", "journal.jsonl", "protocol.yaml"})


@dataclass
class Found:
    """What ``discover`` found under the paths."""

    files: list[tuple[Path, Path | None]]  # trial file, its session folder or None
    responses: list[Path]
    folders: list[Path]  # session folders
    others: list[Path]  # other files of an original-rig tree (listed as skipped)


def discover(paths: Iterable[Path]) -> Found:
    """Trial files with their session folders, responses files, session folders, and the
    other files of an original-rig tree."""
    files: list[tuple[Path, Path | None]] = []
    responses: list[Path] = []
    folders: list[Path] = []
    others: list[Path] = []
    for p in map(Path, paths):
        if not p.exists():
            raise AnalysisInputError(p, None, "no such file or folder")
        if p.is_file() and p.name in SIDE_FILES:
            continue  # our own non-recording files, e.g. from a glob like sessions/P01/*
        if p.is_file() and p.name == "manifest.json":
            p = p.parent  # the whole session it describes
        if p.is_file():
            if readers.responses_phase(p) is not None:
                responses.append(p)
                if (p.parent / "manifest.json").exists():  # read with its session's schedule
                    folders.append(p.parent)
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
            responses += responses_files(man.parent)
        tree = [] if manifests else sorted(f for f in p.rglob("*") if f.is_file())
        rig = [f for f in tree if legacy.is_legacy_file(f)]
        files.extend((f, None) for f in rig)
        others.extend(f for f in tree if not legacy.is_legacy_file(f))
        if not manifests and not rig:
            others.clear()
            answers = responses_files(p)
            files.extend((f, None) for f in sorted(p.glob("*.csv")) if f not in answers)
            responses += answers
    return Found(files, responses, list(dict.fromkeys(folders)), others)


def _read_sessions(folders: list[Path], skip: Callable[[Path, AnalysisInputError], None]
                   ) -> dict[Path, Session]:
    out = {}
    for folder in folders:
        journal = folder / "journal.jsonl"
        try:
            out[folder] = Session(folder, readers.read_manifest(folder / "manifest.json"),
                                  readers.read_journal(journal) if journal.exists() else [])
        except AnalysisInputError as exc:
            skip(folder, exc)
    return out


def _sniff_all(files: list[Path], fmt: str, skip: Callable[[Path, AnalysisInputError], None]
               ) -> tuple[list[Path], str | None]:
    """Formats first: a mixed call fails before any parsing. Returns the readable files."""
    first: tuple[Path, str] | None = None
    ok = []
    for path in files:
        try:
            head = readers.read_head(path)
            found = readers.sniff_format(path, head)
        except AnalysisInputError as exc:
            skip(path, exc)
            continue
        if fmt != "auto" and found != fmt:
            raise AnalysisInputError(path, 1,
                                     f"is a {found} file, but the format asked for is {fmt}")
        if first is None:
            first = (path, found)
        elif found != first[1]:
            raise AnalysisInputError(
                path, 1, f"mixed formats in one call: this is {found}, but {first[0]} is "
                f"{first[1]}; analyse them separately"
            )
        ok.append(path)
    return ok, first[1] if first else None


def load(paths: Iterable[Path], fmt: str = "auto",
         progress: Callable[[Iterable, int], Iterable] | None = None,
         options: LoadOptions | None = None) -> Dataset:
    """Read every trial under ``paths`` (``fmt`` is auto, session or legacy-ros)."""
    opts = options or LoadOptions(fmt=fmt)
    reg = or_installed(opts.kinds)
    paths = list(paths)
    found = discover(paths)
    if not found.files and not found.responses:
        raise AnalysisInputError(Path(", ".join(map(str, paths))), None, "no recordings found")
    unreadable: list[tuple[Path, str]] = []

    def skip(path: Path, exc: AnalysisInputError) -> None:
        if not opts.keep_going:
            raise exc
        unreadable.append((path, str(exc)))

    sessions = _read_sessions(found.folders, skip)
    choice = selection.choose(list(sessions.values()), opts.include_aborted,
                              opts.allow_mixed_protocols, opts.protocol, opts.protocol_sha)
    used = {s.path for s in choice.used}
    files = [(p, f) for p, f in found.files if f is None or f in used]
    response_files = [r for r in found.responses
                      if r.parent not in found.folders or r.parent in used]
    if not files and not response_files:
        why = "; ".join([*(f"{s.path}: {reason}" for s, reason in choice.skipped[:3]),
                         *(f"{p}: unreadable" for p, _ in unreadable[:3])])
        raise AnalysisInputError(Path(", ".join(map(str, paths))), None,
                                 f"every session was skipped ({why})")

    q0_files = [p for p, _ in files if p.name == legacy.Q0_SEARCH_NAME]
    readable, source = _sniff_all([p for p, _ in files if p.name != legacy.Q0_SEARCH_NAME],
                                  opts.fmt, skip)
    wrap = progress or (lambda it, total: it)
    trials: list[Trial] = []
    inventory = None
    if source == readers.LEGACY or (source is None and q0_files):
        # every file is sorted into its experiment, the unreadable too: they are that
        # experiment's skipped files
        inventory = legacy.classify([*(p for p, _ in files), *found.others],
                                    opts.controller_map)
        ok = set(readable)
        study = reg.kinds("handshakes")[0]
        jobs: list[tuple[Path, str | None, str, bool, str]] = [
            (p, c, legacy.TRIALS, opts.keep_going, study) for p, c in inventory.trials
            if p in ok]
        jobs += [(p, None, legacy.DELAY_TEST, opts.keep_going, study) for p in inventory.delays
                 if p in ok]
        with _legacy_pool(len(jobs), opts.workers) as pool:
            # pool.map submits (forks) at once, before a progress thread starts
            results = (pool.map(_legacy_worker, jobs, chunksize=4) if pool
                       else map(_legacy_worker, jobs))
            for (path, *_), (trial, caught, error) in zip(jobs, wrap(results, len(jobs)),
                                                          strict=True):
                for message in caught:
                    warnings.warn(message, readers.TornRowWarning, stacklevel=2)
                if error is not None:
                    skip(path, error)
                else:
                    trials.append(trial)
    else:
        folder_of = dict(files)
        for path in wrap(readable, len(readable)):
            folder = folder_of[path]
            try:
                trials.append(session_trial(path, sessions.get(folder) if folder else None,
                                            keep_going=opts.keep_going, kinds=reg.kinds()))
            except AnalysisInputError as exc:
                skip(path, exc)
    responses = []
    for f in response_files:
        session = sessions.get(f.parent)
        by_trial = (likert.phase_of_trial(session.manifest,
                                          likert.session_phases(f.parent, reg))
                    if session is not None else None)
        try:
            responses += readers.read_responses(f, by_trial)
        except AnalysisInputError as exc:
            skip(f, exc)
    trials.sort(key=lambda t: (natural_key(t.participant), t.controller, t.index,
                               str(t.path)))
    return Dataset(source or readers.SESSION, trials, choice.used, responses,
                   skipped_sessions=choice.skipped, widened=choice.widened,
                   unreadable=unreadable, inventory=inventory,
                   q0_search_rows={p: readers.count_rows(p) for p in
                                   (inventory.q0_search if inventory else [])},
                   keep_going=opts.keep_going, kinds=reg)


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
