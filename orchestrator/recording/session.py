"""The session folder: manifest (replaced atomically), trial CSVs (written through), journal.

Layout (docs/design.md "Session folder")::

    sessions/<participant>/<UTC yyyymmddTHHMMSSZ>-<protocol name>/
        manifest.json  protocol.yaml  journal.jsonl  NN-<phase>[-<ctrl>].csv
        responses-<phase>.csv  (one per questionnaire phase; older sessions: responses.csv)

Nothing here overwrites data: a session folder that exists is refused, and a trial redone on
resume moves the earlier file aside as ``...-interrupted-K.csv``.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import re
import shutil
from collections.abc import Callable, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from hardware.base import Clock
from orchestrator import __version__
from orchestrator.control.clock import MonotonicClock
from orchestrator.control.record import TickRecord
from orchestrator.core.ids import PARTICIPANT_ID, PARTICIPANT_ID_RULE, is_participant_id
from orchestrator.recording import storage

# the rule lives in orchestrator/core/ids.py (this name: old callers)
PARTICIPANT_RE = PARTICIPANT_ID
PROTOCOL_NAME_RE = re.compile(r"^[a-z0-9_-]+$")
TRIAL_COLUMNS: list[str] = [
    "FSR1", "FSR2", "FSR3", "q_output", "q_ref",  # the thesis format: first five, in order
    "t", "F_h", "contact", "F_r", "current_mA",
    "FSR1_raw", "FSR2_raw", "FSR3_raw", "seq", "phase", "trial", "controller",
]  # fmt: skip
# after every other column (the phase's own too): the board's clock, and the sample's time on
# the host clock after the clock fit (hardware/clock_fit.py); empty before the first sample
CLOCK_COLUMNS: list[str] = ["t_board_s", "t_sample_s"]
# last, and only for a hand with several motors: each motor's position, its reference and its
# current (hardware.base.MotorState); q_output and q_ref stay the hand's one closure


def motor_columns(motors: int) -> list[str]:
    """``motor1_q, motor2_q, motor1_ref, motor2_ref, motor1_mA, motor2_mA`` for two motors;
    none for a one-motor hand."""
    if motors < 2:
        return []
    ks = range(1, motors + 1)
    return ([f"motor{k}_q" for k in ks] + [f"motor{k}_ref" for k in ks]
            + [f"motor{k}_mA" for k in ks])
RESPONSE_COLUMNS = ["participant", "trial", "controller", "Q1", "Q2", "Q3", "Q4", "Q5", "time_utc"]
#: the answers of one questionnaire phase: its own file, so that each header holds exactly its
#: phase's question ids (one file for every phase filed a second phase's answers under the
#: first one's header); sessions written before that have a single ``responses.csv``
RESPONSES_FILE = re.compile(r"^responses(?:-(?P<phase>[^/]+))?\.csv$")


def responses_name(phase: str) -> str:
    """``responses-<phase>.csv``: the file of one questionnaire phase's answers."""
    return f"responses-{phase}.csv"
JOURNAL_SOURCES = frozenset({"operator", "loop", "safety", "machine", "timer", "lsl"})
FLUSH_INTERVAL_S = 0.1


def utc_now() -> datetime:
    """Wall-clock UTC, for human-readable stamps only (run time comes from the clock)."""
    return datetime.now(UTC)


def _iso(dt: datetime) -> str:
    return dt.astimezone(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def _atomic_write_json(path: Path, data: Mapping[str, Any]) -> None:
    """Temp, fsync, rename: a reader sees the old manifest or the new one, never half; the
    mode is every session file's (storage.file_mode)."""
    text = json.dumps(data, indent=2, sort_keys=False, default=str) + "\n"
    storage.atomic_write_text(path, text, prefix=".manifest-")


def q0_store_path(sessions_root: Path, participant: str) -> Path:
    """Where a participant's q0 is kept between sessions."""
    return Path(sessions_root) / participant / "q0.json"


def load_stored_q0(sessions_root: Path, participant: str) -> int | None:
    """The q0 calibrated in an earlier session of this participant, if any."""
    try:
        return int(json.loads(q0_store_path(sessions_root, participant).read_text())["q0"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def store_q0(sessions_root: Path, participant: str, q0: int, method: str,
             session: Path) -> None:
    """Keep ``q0`` for the participant's later sessions: written whole or not at all
    (temp file, fsync, rename), so a crash never leaves half a q0 behind."""
    _atomic_write_json(q0_store_path(sessions_root, participant),
                       {"q0": int(q0), "method": method, "session": str(session),
                        "utc": _iso(utc_now())})


def _fmt(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, bool):
        return int(value)
    return value


# the numeric columns of TRIAL_COLUMNS, then the text ones (phase, trial, controller, extras)
_ROW = ",".join(["%s"] * 14) + ",%s\n"


def _csv_line(values: Sequence[Any]) -> str:
    """``values`` as csv.writer writes them (quoted where needed), without the line end."""
    out = io.StringIO()
    # the trial file's own line end, so a field holding one is quoted as in a whole row
    csv.writer(out, lineterminator="\n").writerow([_fmt(v) for v in values])
    return out.getvalue()[:-1]


def _motor_text(motors: Sequence[Any], n: int) -> str:
    """The motor columns of one row (empty fields before the first reading)."""
    if len(motors) != n:
        return "," * (3 * n)
    return "".join(f",{m.position}" for m in motors) + "".join(
        f",{m.reference}" for m in motors) + "".join(f",{m.current_ma}" for m in motors)


class TrialWriter:
    """One trial CSV: header, then rows appended and flushed at least every 100 ms of clock time."""

    def __init__(
        self,
        path: Path,
        columns: Sequence[str],
        *,
        clock: Clock,
        flush_interval_s: float = FLUSH_INTERVAL_S,
        motors: int = 1,
    ) -> None:
        self.path = path
        self.columns = list(columns)
        self._motors = motors if motors >= 2 else 0  # the motor columns close the row
        self._clock = clock
        self._flush_interval_s = flush_interval_s
        self._file = storage.open_text(path, "x", newline="")  # long-lived
        self._csv = csv.writer(self._file, lineterminator="\n")
        self._csv.writerow(self.columns)
        self._file.flush()
        self._last_flush = clock.now()
        self._tails: dict[tuple, str] = {}
        body = self.columns[:len(self.columns) - len(motor_columns(motors))]
        self._clocked = body[-len(CLOCK_COLUMNS):] == CLOCK_COLUMNS
        self.rows = 0

    def write(
        self,
        rec: TickRecord,
        *,
        phase: str,
        trial: int,
        controller: str | None,
        extra: Sequence[Any] = (),
    ) -> None:
        """Append one loop tick in the ``TRIAL_COLUMNS`` order, then ``extra``, then the
        ``CLOCK_COLUMNS`` when the file has them."""
        n = len(TRIAL_COLUMNS) + len(extra) + (len(CLOCK_COLUMNS) if self._clocked else 0)
        n += 3 * self._motors
        if len(self.columns) != n:
            raise ValueError(f"{self.path.name}: row has {n} values for {len(self.columns)} "
                             "columns")
        inp = rec.inputs
        f1, f2, f3 = inp.fsr_n
        s = inp.sample
        r1: int | str
        r2: int | str
        r3: int | str
        seq: int | str
        if s is not None:
            raw = s.raw
            if len(raw) >= 3:
                r1, r2, r3, seq = raw[0], raw[1], raw[2], s.seq
            else:  # a sensor with fewer channels (a load cell: millinewtons in the first)
                r1 = raw[0] if raw else ""
                r2 = raw[1] if len(raw) > 1 else ""
                r3, seq = "", s.seq
        else:
            r1 = r2 = r3 = seq = ""
        key = (phase, trial, controller, *extra)
        tail = self._tails.get(key)
        if tail is None:  # the text columns, quoted as csv would; the same for a whole trial
            tail = self._tails[key] = _csv_line([phase, trial, controller or "", *extra])
            if len(self._tails) > 64:  # extra columns that change every tick: no point keeping
                self._tails.clear()
        if self._clocked:
            tail += ",," if s is None else f",{s.board_time_us / 1e6!r},{s.t_sample!r}"
        if self._motors:
            tail += _motor_text(inp.motors, self._motors)
        F_r = rec.F_r
        # one '%' with str() of each number, which is what csv.writer writes for int and float
        self._file.write(_ROW % (
            f1, f2, f3, inp.q_output, rec.q_ref,
            inp.t, inp.F_h, int(inp.contact), "" if F_r is None else F_r,
            inp.current_ma, r1, r2, r3, seq, tail,
        ))  # fmt: skip
        self.rows += 1
        now = self._clock.now()
        if now - self._last_flush >= self._flush_interval_s:
            self._file.flush()
            self._last_flush = now

    def write_row(self, values: Sequence[Any]) -> None:
        """Append a row as given (``None`` -> empty, ``bool`` -> 0/1)."""
        if len(values) != len(self.columns):
            raise ValueError(
                f"{self.path.name}: row has {len(values)} values for {len(self.columns)} columns"
            )
        self._csv.writerow([_fmt(v) for v in values])
        self.rows += 1
        now = self._clock.now()
        if now - self._last_flush >= self._flush_interval_s:
            self._file.flush()
            self._last_flush = now

    def flush(self) -> None:
        """Push buffered rows to the OS now."""
        self._file.flush()
        self._last_flush = self._clock.now()

    def close(self) -> None:
        """Flush, fsync and close (idempotent)."""
        if self._file.closed:
            return
        try:
            self._file.flush()
            os.fsync(self._file.fileno())
        finally:  # a full disk fails the flush: the descriptor is closed all the same
            self._file.close()

    def __enter__(self) -> TrialWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Session:
    """A session folder being written. Make one with :meth:`create` or :meth:`open_existing`."""

    def __init__(
        self,
        path: Path,
        manifest: dict[str, Any],
        *,
        clock: Clock,
        utc: Callable[[], datetime] = utc_now,
    ) -> None:
        self.path = path
        self.manifest = manifest
        self.clock = clock
        self._utc = utc
        self._journal = storage.open_text(path / "journal.jsonl", "a")
        self._listeners: list[Callable[[dict[str, Any]], None]] = []

    # -- making and opening ----------------------------------------------------------------
    @classmethod
    def create(
        cls,
        root: Path,
        participant: str,
        protocol_name: str,
        protocol_path: Path,
        *,
        clock: Clock,
        utc: datetime | None = None,
        utc_source: Callable[[], datetime] = utc_now,
    ) -> Session:
        """Make ``root/<participant>/<UTC>-<protocol>/``; refuses one that exists."""
        if not is_participant_id(participant):
            raise ValueError(f"participant id {participant!r} is not valid: use "
                             f"{PARTICIPANT_ID_RULE}")
        if not PROTOCOL_NAME_RE.match(protocol_name):
            raise ValueError(f"protocol name {protocol_name!r} is not valid: use [a-z0-9_-]+")
        protocol_path = Path(protocol_path)
        started = utc or utc_source()
        stamp = started.astimezone(UTC).strftime("%Y%m%dT%H%M%SZ")
        path = Path(root) / participant / f"{stamp}-{protocol_name}"
        if path.exists():
            raise ValueError(f"session folder {path} already exists; refusing to write into it")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.mkdir()  # raises if another process made it in the meantime
        shutil.copyfile(protocol_path, path / "protocol.yaml")
        digest = hashlib.sha256((path / "protocol.yaml").read_bytes()).hexdigest()
        manifest: dict[str, Any] = {
            "participant": participant,
            "protocol_name": protocol_name,
            "protocol_file": str(protocol_path),
            "protocol_sha256": digest,
            "software_version": __version__,
            "seed": None,
            "schedule": [],
            "q0": None,
            "hardware": {},
            "started_utc": _iso(started),
            "ended_utc": None,
            "status": "running",
            "reason": None,
            "resumes": [],  # one entry per resume: {at_trial, previous_status, ...}
            "checklist": {},
        }
        _atomic_write_json(path / "manifest.json", manifest)
        return cls(path, manifest, clock=clock, utc=utc_source)

    @classmethod
    def open_existing(
        cls,
        path: Path,
        *,
        clock: Clock | None = None,
        utc: Callable[[], datetime] = utc_now,
    ) -> Session:
        """Open a session folder to resume it: the journal and responses are appended to."""
        path = Path(path)
        manifest_path = path / "manifest.json"
        if not manifest_path.is_file():
            raise ValueError(f"{path} is not a session folder (no manifest.json)")
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        return cls(path, manifest, clock=clock or MonotonicClock(), utc=utc)

    # -- writing ---------------------------------------------------------------------------
    def update_manifest(self, **changes: Any) -> None:
        """Apply ``changes`` and replace manifest.json atomically."""
        self.manifest.update(changes)
        _atomic_write_json(self.path / "manifest.json", self.manifest)

    def journal(self, source: str, event: str, **details: Any) -> None:
        """Append one event line (``t`` from the run's clock, ``utc`` wall time) and flush."""
        if source not in JOURNAL_SOURCES:
            raise ValueError(f"journal source must be one of {sorted(JOURNAL_SOURCES)}: {source!r}")
        line = {"t": self.clock.now(), "utc": _iso(self._utc()), "source": source, "event": event}
        line.update(details)
        self._journal.write(json.dumps(line, default=str) + "\n")
        self._journal.flush()
        for listener in self._listeners:
            listener(line)

    def add_journal_listener(self, listener: Callable[[dict[str, Any]], None]) -> None:
        """Call ``listener(line)`` after each journal line is written (in the writer's thread:
        it must return at once, e.g. by queueing the line; the LSL markers do)."""
        self._listeners.append(listener)

    def remove_journal_listener(self, listener: Callable[[dict[str, Any]], None]) -> None:
        """Stop calling ``listener`` (no error when it was not added)."""
        if listener in self._listeners:
            self._listeners.remove(listener)

    def trial_path(self, index: int, phase: str, controller: str | None = None) -> Path:
        """``NN-<phase>[-<controller>].csv`` in this session."""
        name = f"{index:02d}-{phase}" + (f"-{controller}" if controller else "")
        return self.path / f"{name}.csv"

    def trial_writer(
        self,
        index: int,
        phase: str,
        controller: str | None = None,
        extra_columns: Sequence[str] = (),
        motors: int = 1,
    ) -> TrialWriter:
        """A writer for trial ``index``; an earlier file (a redone trial) is moved aside. A
        hand of several ``motors`` adds each motor's columns after all the others."""
        path = self.trial_path(index, phase, controller)
        if path.exists():
            k = 1
            while (aside := path.with_name(f"{path.stem}-interrupted-{k}.csv")).exists():
                k += 1
            os.rename(path, aside)
            self.journal("machine", "trial_file_moved_aside", file=path.name, to=aside.name)
        return TrialWriter(path, [*TRIAL_COLUMNS, *extra_columns, *CLOCK_COLUMNS,
                                  *motor_columns(motors)], clock=self.clock, motors=motors)

    def append_response(self, trial: int, controller: str | None, answers: Mapping[str, int],
                        questions: Sequence[str] = tuple(RESPONSE_COLUMNS[3:8]),
                        scale: int = 7, *, phase: str) -> None:
        """Append one questionnaire to ``responses-<phase>.csv`` (one column per question id,
        in the protocol's order; answers 1..``scale``), fsynced."""
        if set(answers) != set(questions):
            raise ValueError(f"answers must cover exactly {list(questions)}, "
                             f"got {sorted(answers)}")
        for q in questions:
            a = answers[q]
            if isinstance(a, bool) or not isinstance(a, int) or not 1 <= a <= scale:
                raise ValueError(f"answer {q}={a!r} is not an integer from 1 to {scale}")
        path = self.path / responses_name(phase)
        new = not path.exists()
        with storage.open_text(path, "a", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            if new:
                w.writerow([*RESPONSE_COLUMNS[:3], *questions, RESPONSE_COLUMNS[-1]])
            row = [self.manifest["participant"], trial, controller]
            w.writerow([*row, *(answers[q] for q in questions), _iso(self._utc())])
            f.flush()
            os.fsync(f.fileno())

    def close(self) -> None:
        """Close the journal (idempotent)."""
        if not self._journal.closed:
            try:
                self._journal.flush()
                os.fsync(self._journal.fileno())
            finally:
                self._journal.close()
