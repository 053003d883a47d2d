"""Readers of the recording formats: session trial CSVs, the original ROS rig's files,
questionnaire answers, manifests and journals.

Numbers are parsed by ``np.loadtxt`` straight from the file (its C parser is the fast path);
only when that fails, or a cheap shape check disagrees, does a line-by-line scan run to name
the offending line. A torn last row (a line without its newline, as after a crash) is dropped
with a warning.
"""

from __future__ import annotations

import csv
import json
import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.analysis.errors import AnalysisInputError, shown

try:  # the writer's own list of columns, when the writer is installed
    from orchestrator.recording.session import TRIAL_COLUMNS as _WRITER_COLUMNS
except ImportError:  # mirror docs/design.md ("Trial CSV")
    _WRITER_COLUMNS = (
        "FSR1,FSR2,FSR3,q_output,q_ref,t,F_h,contact,F_r,current_mA,"
        "FSR1_raw,FSR2_raw,FSR3_raw,seq,phase,trial,controller"
    ).split(",")

try:
    from orchestrator.recording.session import RESPONSES_FILE as _RESPONSES_FILE
except ImportError:  # mirror docs/design.md ("Session folder")
    _RESPONSES_FILE = re.compile(r"^responses(?:-(?P<phase>[^/]+))?\.csv$")

TRIAL_COLUMNS: tuple[str, ...] = tuple(_WRITER_COLUMNS)
FIRST_FIVE = ("FSR1", "FSR2", "FSR3", "q_output", "q_ref")
LEGACY_COLUMNS = ("FSR1", "FSR2", "FSR3", "q_ref", "current")
#: numeric columns analysis uses when present; the rest (strings, F_r which may be empty) are
#: not parsed as numbers
NUMERIC_WANTED = (
    "FSR1", "FSR2", "FSR3", "q_output", "q_ref", "t", "F_h", "contact",
    "FSR1_raw", "FSR2_raw", "FSR3_raw", "load_cell_N", "delay_s", "level",
    "t_board_s", "t_sample_s",  # the clock columns; sessions before them have neither
)
SESSION_REQUIRED = ("FSR1", "FSR2", "q_ref", "t", "F_h", "contact")
STRING_COLUMNS = ("phase", "trial", "controller")
QUESTION_COLUMNS = ("Q1", "Q2", "Q3", "Q4", "Q5")
RESPONSE_COLUMNS = ("participant", "trial", "controller", *QUESTION_COLUMNS, "time_utc")

SESSION = "session"
LEGACY = "legacy-ros"


class TornRowWarning(UserWarning):
    """A last row without its newline was dropped (the file was cut mid-write)."""


@dataclass
class SessionTable:
    """A session trial CSV: numeric columns by header name, and the first row's strings."""

    path: Path
    columns: dict[str, np.ndarray]
    strings: dict[str, str]
    n_rows: int


def read_bytes(path: Path, limit: int = -1) -> bytes:
    """The file's bytes (the first ``limit`` when >= 0); an OSError becomes a one-line input
    error naming the file."""
    try:
        with path.open("rb") as fh:
            return fh.read(limit)
    except OSError as exc:
        raise AnalysisInputError(path, None, f"cannot read: {exc.strerror or exc}") from exc


def read_head(path: Path) -> bytes:
    """The first 4 KiB, enough to tell the format."""
    return read_bytes(path, 4096)


def read_text(path: Path) -> str:
    """The file as UTF-8 text; anything else is an input error, not a traceback."""
    data = read_bytes(path)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise AnalysisInputError(path, line, "not UTF-8 text (a binary file?): "
                                 f"{shown(data[exc.start:exc.start + 40])}") from exc


def line_of_row(path: Path, row: int, skip: int = 0) -> int:
    """The 1-based line of data row ``row`` (0-based, blank lines not counted) after ``skip``
    header lines: the reader's row index made into what an editor shows."""
    seen = -1
    for lineno, raw in enumerate(read_bytes(path).splitlines(), start=1):
        if lineno <= skip or not raw.strip():
            continue
        seen += 1
        if seen == row:
            return lineno
    return skip + row + 1


def count_rows(path: Path) -> int:
    """Non-blank lines of a file (the q0 search, which the analysis lists but does not fit)."""
    return sum(1 for raw in read_bytes(path).splitlines() if raw.strip())


def _first_line(data: bytes) -> str:
    end = data.find(b"\n")
    return (data if end < 0 else data[:end]).decode("utf-8", "backslashreplace").strip()


def is_number(text: str) -> bool:
    """True when ``float(text)`` succeeds."""
    try:
        float(text)
    except ValueError:
        return False
    return True


def sniff_format(path: Path, data: bytes | None = None) -> str:
    """``session`` (header starting FSR1,FSR2,FSR3) or ``legacy-ros`` (5 numbers a line)."""
    data = read_bytes(path) if data is None else data
    if not data.strip():
        raise AnalysisInputError(path, 1, "empty file")
    first = _first_line(data.lstrip(b"\r\n"))
    fields = [f.strip() for f in first.split(",")]
    if tuple(fields[:3]) == FIRST_FIVE[:3]:
        return SESSION
    if len(fields) == 5 and all(is_number(f) for f in fields):
        return LEGACY
    raise AnalysisInputError(
        path, 1, "neither a session trial CSV (header FSR1,FSR2,FSR3,q_output,q_ref,...) nor "
        f"an original-rig file (5 numbers separated by ', '): {shown(first)}"
    )


def _drop_torn_row(path: Path, data: bytes, n_fields: int, wanted: list[int]) -> bytes:
    """Drop a last line that lacks its newline and is incomplete; keep it if it is whole."""
    if data.endswith(b"\n"):
        return data
    cut = data.rfind(b"\n") + 1
    last = data[cut:].decode("utf-8", "backslashreplace").rstrip("\r")
    fields = last.split(",")
    if len(fields) == n_fields and all(is_number(fields[i]) for i in wanted):
        return data + b"\n"
    line = data.count(b"\n", 0, cut) + 1
    warnings.warn(f"{path}:{line}: torn last row dropped ({shown(last)})", TornRowWarning,
                  stacklevel=3)
    return data[:cut]


def _scan_for_error(path: Path, data: bytes, names: list[str], wanted: list[int],
                    skip: int) -> None:
    """The slow path: find and report the first bad line (raises), or return if none."""
    n_fields = len(names)
    for lineno, raw in enumerate(data.decode("utf-8", "backslashreplace").splitlines(),
                                 start=1):
        if lineno <= skip or not raw.strip():
            continue
        fields = raw.split(",")
        if len(fields) != n_fields:
            raise AnalysisInputError(
                path, lineno, f"expected {n_fields} fields, found {len(fields)}"
            )
        for i in wanted:
            if not is_number(fields[i]):
                raise AnalysisInputError(
                    path, lineno,
                    f"column {names[i]!r}: {shown(fields[i].strip())} is not a number"
                )


def _loadtxt(path: Path, data: bytes, names: list[str], wanted: list[int] | None, skip: int,
             trusted: bool) -> np.ndarray:
    """Parse ``wanted`` columns (all when None); on failure point at the line."""
    index = list(range(len(names))) if wanted is None else wanted
    if not trusted:
        _scan_for_error(path, data, names, index, skip)
    try:
        source = str(path) if trusted else data.decode("utf-8", "replace").splitlines()
        values = np.loadtxt(source, delimiter=",", comments=None, skiprows=skip,
                            usecols=wanted, ndmin=2, dtype=np.float64)
    except ValueError as exc:
        _scan_for_error(path, data, names, index, skip)
        raise AnalysisInputError(path, None, f"cannot parse: {shown(str(exc))}") from exc
    if values.shape[1] != len(index):  # every row agreed on a wrong width
        _scan_for_error(path, data, names, index, skip)
    return values


_LEGACY_INT_TAIL = np.dtype([("FSR1", "f8"), ("FSR2", "f8"), ("FSR3", "f8"), ("q_ref", "i8"),
                             ("current", "i8")])


def _ends_with_newline(path: Path) -> bool:
    """True when the file's last byte is a newline (no torn row): one byte read, not all."""
    try:
        with path.open("rb") as fh:
            fh.seek(0, 2)
            if fh.tell() == 0:
                return False
            fh.seek(-1, 2)
            return fh.read(1) == b"\n"
    except OSError:
        return False  # the slow path names the error


def read_legacy(path: Path, data: bytes | None = None) -> dict[str, np.ndarray]:
    """An original-rig file as columns FSR1, FSR2, FSR3, q_ref, current (1-D arrays)."""
    names = list(LEGACY_COLUMNS)
    if data is None and _ends_with_newline(path):
        # the fast path: np.loadtxt reads the file itself (the bytes are read only on error),
        # q_ref and current first as integers (ticks, mA: parsing ints is cheaper), else floats
        dtypes: tuple[Any, ...] = (_LEGACY_INT_TAIL, np.float64)  # records, then a 2-D array
        for dtype in dtypes:
            try:
                values = np.loadtxt(str(path), delimiter=",", comments=None, ndmin=1,
                                    dtype=dtype)
            except ValueError:
                continue
            if dtype is np.float64:
                if values.ndim == 2 and values.shape[1] == len(names) and len(values):
                    return {n: values[:, i] for i, n in enumerate(names)}
                break
            if values.ndim == 1 and len(values):
                # contiguous copies (64 us a file): every later pass over a strided field
                # view costs ten times more than over a copy
                return {n: np.ascontiguousarray(values[n]) for n in names}
    raw = read_bytes(path) if data is None else data
    if not raw.strip():
        raise AnalysisInputError(path, 1, "empty file")
    fixed = _drop_torn_row(path, raw, 5, list(range(5)))
    if not fixed.strip():
        raise AnalysisInputError(path, 1, "no complete row")
    # without usecols, loadtxt itself refuses rows whose width differs from the first's
    values = _loadtxt(path, fixed, names, None, 0, fixed is raw)
    return {n: values[:, i] for i, n in enumerate(names)}


def read_session_trial(path: Path, data: bytes | None = None,
                       required: tuple[str, ...] = SESSION_REQUIRED) -> SessionTable:
    """A session trial CSV, read by header name (column order after the first five is free)."""
    raw = read_bytes(path) if data is None else data
    if not raw.strip():
        raise AnalysisInputError(path, 1, "empty file")
    names = [n.strip() for n in _first_line(raw).split(",")]
    missing = [c for c in required if c not in names]
    if missing:
        raise AnalysisInputError(
            path, 1, f"missing column {', '.join(map(repr, missing))} (header: {','.join(names)})"
        )
    if tuple(names[:5]) != FIRST_FIVE:
        raise AnalysisInputError(path, 1, f"the first five columns must be {','.join(FIRST_FIVE)}")
    present = [n for n in NUMERIC_WANTED if n in names]
    wanted = [names.index(n) for n in present]
    fixed = _drop_torn_row(path, raw, len(names), wanted)
    n_rows = fixed.count(b"\n") - 1
    if n_rows <= 0:
        return SessionTable(path, {n: np.empty(0) for n in present}, {}, 0)
    values = _loadtxt(path, fixed, names, wanted, 1, fixed is raw)
    columns = {n: values[:, i] for i, n in enumerate(present)}
    second = fixed.split(b"\n", 2)[1].decode("utf-8", "replace")
    row = next(csv.reader([second]))
    strings = {n: row[names.index(n)].strip() for n in STRING_COLUMNS
               if n in names and names.index(n) < len(row)}
    return SessionTable(path, columns, strings, len(values))


@dataclass(frozen=True)
class Response:
    """One questionnaire answer set (a row of a responses file)."""

    participant: str
    trial: int
    controller: str
    answers: dict[str, float]
    phase: str = ""  # the questionnaire phase; "" when the file does not say


#: a legacy ``responses.csv`` row's phase and question ids, by its trial number
PhaseOfTrial = Mapping[int, tuple[str, Sequence[str]]]


def responses_phase(path: Path) -> str | None:
    """The phase a ``responses-<phase>.csv`` holds; "" for a legacy ``responses.csv``; None
    when the name is neither."""
    m = _RESPONSES_FILE.match(path.name)
    return None if m is None else (m["phase"] or "")


def read_responses(path: Path, phase_of_trial: PhaseOfTrial | None = None) -> list[Response]:
    """A responses file: participant,trial,controller, one column per question, time_utc.

    ``responses-<phase>.csv`` holds one phase's answers under its own header. A legacy
    ``responses.csv`` held every phase's answers under the first phase's header; with
    ``phase_of_trial`` (from the session's schedule and protocol copy) each row is read with
    its own trial's phase and question ids, as it was written."""
    text = read_text(path)
    if not text.strip():
        raise AnalysisInputError(path, 1, "empty file")
    rows = list(csv.reader(text.splitlines()))
    header = [h.strip() for h in rows[0]]
    missing = [c for c in ("participant", "controller") if c not in header]
    if missing:
        raise AnalysisInputError(path, 1, f"missing column {', '.join(map(repr, missing))}")
    # every other column is a question: a protocol names its own (Q1..Q5 in the thesis)
    questions = [q for q in header if q and q not in RESPONSE_COLUMNS[:3] + RESPONSE_COLUMNS[-1:]]
    if not questions:
        raise AnalysisInputError(path, 1, "no question columns (expected e.g. Q1..Q5)")
    file_phase = responses_phase(path) or ""
    by_trial = phase_of_trial if file_phase == "" else None
    out: list[Response] = []
    last = len(rows)
    for lineno, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        columns, phase = header, file_phase
        at = header.index("trial") if "trial" in header else len(row)
        trial_text = row[at].strip() if at < len(row) else ""
        trial = int(float(trial_text)) if is_number(trial_text) else -1
        if by_trial and trial in by_trial:  # the row's own phase, not the first one's header
            phase, ids = by_trial[trial]
            columns = [*RESPONSE_COLUMNS[:3], *ids, RESPONSE_COLUMNS[-1]]
        if len(row) != len(columns):
            if lineno == last and not text.endswith("\n"):
                warnings.warn(f"{path}:{lineno}: torn last row dropped", TornRowWarning,
                              stacklevel=2)
                continue
            raise AnalysisInputError(path, lineno, f"expected {len(columns)} fields, "
                                     f"found {len(row)}")
        rec = dict(zip(columns, (c.strip() for c in row), strict=True))
        answers: dict[str, float] = {}
        for q in (c for c in columns if c not in RESPONSE_COLUMNS[:3] + RESPONSE_COLUMNS[-1:]):
            if not is_number(rec[q]):
                raise AnalysisInputError(path, lineno,
                                         f"column {q!r}: {shown(rec[q])} is not a number")
            answers[q] = float(rec[q])
        out.append(Response(rec["participant"], trial, rec["controller"], answers, phase))
    return out


def read_manifest(path: Path) -> dict:
    """``manifest.json`` as a dict (a clear error if it is not JSON)."""
    try:
        return json.loads(read_text(path))
    except json.JSONDecodeError as exc:
        raise AnalysisInputError(path, exc.lineno, f"not valid JSON: {exc.msg}") from exc


def schedule_trials(manifest: dict) -> list[dict]:
    """The frozen schedule's trials a manifest keeps (``schedule: {trials: [...]}``; a bare
    list in older manifests): each with its ``index``, ``phase``, ``kind`` and ``controller``."""
    sched = manifest.get("schedule") or {}
    trials = sched.get("trials", []) if isinstance(sched, dict) else sched
    return [t for t in trials if isinstance(t, dict)] if isinstance(trials, list) else []


def read_journal(path: Path) -> list[dict]:
    """``journal.jsonl``: one event a line; a torn last line is dropped with a warning."""
    text = read_text(path)
    lines = text.splitlines()
    events: list[dict] = []
    for lineno, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            events.append(json.loads(line))
        except json.JSONDecodeError as exc:
            if lineno == len(lines) and not text.endswith("\n"):
                warnings.warn(f"{path}:{lineno}: torn last line dropped", TornRowWarning,
                              stacklevel=2)
                break
            raise AnalysisInputError(path, lineno, f"not valid JSON: {exc.msg}") from exc
    return events
