"""Lab Streaming Layer outlets for a run: ``<prefix>-sensors``, ``<prefix>-hand`` and
``<prefix>-markers`` (docs/lab-integration.md says what each carries).

The control loop's one thread owns the hardware and must never wait on LSL, nor share its
interpreter lock with LSL's work. So the outlets live in a child process of their own, the
publisher (orchestrator/lab/lsl_publisher.py), and the loop's only work per tick is to pack
one fixed-size record into a shared-memory ring (orchestrator/lab/ring.py: no lock, no
wake-up, no system call; when the ring is full the record is dropped and counted). Journal
lines go the same way, in order, through a second ring. A failure of liblsl (an outlet that
cannot open, a push that raises) or of the publisher itself (it dies) is reported once -- in
the journal, written from the loop's thread, and on the panel -- and the run goes on without
it.

Time stamps are the row's ``t`` for the hand and, for the sensors, the sample's own time on
the host clock (the row's ``t_sample_s``: the board's clock through the clock fit), mapped onto
``pylsl.local_clock()`` by one offset measured when the outlets open: ``lsl = t + offset``. On
the real rig both clocks are the host's monotonic clock. On a virtual-clock dry run the
offset fixes virtual time 0 of the run to the LSL time of the run's start, so a dry run's
streams are as regular as its rows, but run ahead of the wall clock.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Any

from orchestrator import __version__
from orchestrator.lab import lsl_publisher as pub
from orchestrator.lab.ring import Ring

PIP_HINT = "pip install 'handshake-orchestrator[lsl]'  (in a checkout: pip install pylsl)"
TICK_QUEUE = 8192  # records: 80 s of a 100 Hz loop the publisher could fall behind by
MARKER_QUEUE = 4096  # records of up to 1 KB of a journal line each
OPEN_TIMEOUT_S = 10.0  # for the publisher to open its outlets, before the run
CLOSE_TIMEOUT_S = 10.0  # for it to push what is left and close, after the run
CHECK_S = 0.1  # how often the loop's side looks at the publisher's status table
SENSOR_CHANNELS = (("FSR1", "N", "Force"), ("FSR2", "N", "Force"), ("FSR3", "N", "Force"),
                   ("F_h", "N", "Force"))
HAND_CHANNELS = (("q_ref", "ticks", "Position"), ("q_output", "ticks", "Position"),
                 ("current_mA", "mA", "Current"))
NOT_MARKED = frozenset({"external_marker", "lsl_closed"})  # journal events not sent back out
PUBLISHER = "publisher"


class LslMissing(Exception):
    """``pylsl`` (or the liblsl it loads) is not available; the message says what to install."""


def load_pylsl() -> Any:
    """The ``pylsl`` module with liblsl loaded, or LslMissing naming the ``pip install``."""
    try:
        import pylsl

        pylsl.library_version()
    except (ImportError, RuntimeError, OSError) as exc:
        raise LslMissing(f"LSL needs the lsl extra ({type(exc).__name__}: {exc}); "
                         f"install it with: {PIP_HINT}") from None
    return pylsl


@dataclass
class TimeBase:
    """``lsl = t + offset``: the run's clock mapped onto ``pylsl.local_clock()``."""

    offset: float
    virtual: bool

    @classmethod
    def measure(cls, clock: Any, local_clock: Callable[[], float]) -> TimeBase:
        """The offset from the tightest of five brackets of the two clocks."""
        best = None
        for _ in range(5):
            a = local_clock()
            t = clock.now()
            b = local_clock()
            if best is None or b - a < best[0]:
                best = (b - a, (a + b) / 2 - t)
        assert best is not None
        return cls(best[1], bool(getattr(clock, "is_virtual", False)))

    def to_lsl(self, t: float) -> float:
        return t + self.offset

    def from_lsl(self, ts: float) -> float:
        return ts - self.offset


@dataclass
class StreamIds:
    """Names and source ids: the source id is the session's, so it survives a resume."""

    prefix: str
    session_id: str

    def name(self, kind: str) -> str:
        return f"{self.prefix}-{kind}"

    def source_id(self, kind: str) -> str:
        return f"handshake:{self.session_id}:{kind}"


def session_id(session: Any) -> str:
    """``<participant>/<folder>``: unique per session and the same on every resume."""
    path = session.path
    return f"{path.parent.name}/{path.name}"


@dataclass
class Counts:
    """What the streams carried, for the journal and the manifest."""

    sensors: int = 0
    hand: int = 0
    markers: int = 0
    dropped: int = 0
    failures: list[str] = field(default_factory=list)


class LabStreams:
    """The three outlets of one run (in the publisher process) and the loop-side hooks."""

    def __init__(self, pylsl: Any, session: Any, protocol: Any, clock: Any, *,
                 prefix: str = "handshake", mode: str = "run",
                 outlet_factory: Callable[[Any], Any] | None = None,
                 ports: tuple[str | None, str | None] = (None, None)) -> None:
        self.pylsl = pylsl
        self.session = session
        self.protocol = protocol
        self.clock = clock
        self.ids = StreamIds(prefix, session_id(session))
        self.mode = mode
        self.ports = ports  # --hand / --sensors, when they override the protocol's URLs
        self._outlet_factory = outlet_factory  # in the publisher instead of StreamOutlet
        # the shared-memory blocks, made by open() (a listen-only run has none)
        self.ticks: Ring
        self.markers: Ring
        self.status: pub.Status
        self._marker_lock = threading.Lock()  # journal lines may come from any thread
        self.inbox: deque[tuple[str, str, dict[str, Any]]] = deque()  # journal lines to write
        self._warnings: dict[str, str] = {}  # one panel line per kind of trouble
        self.time = TimeBase.measure(clock, pylsl.local_clock)
        self.outlets: dict[str, str] = {}  # kind -> stream name, of the outlets that opened
        self._stop = threading.Event()  # set once closing began
        self._proc: Any = None
        self._alive = False  # the publisher runs and takes records
        self._reported: set[str] = set()  # what was reported failed (once each)
        self._checked_at = 0.0
        self._drop_reported = False
        self._controller: dict[Any, str | None] = {}  # trial -> its controller

    # ------------------------------------------------------------------ opening
    def open(self) -> None:
        """Start the publisher and wait (before the run) until it opened the outlets; an
        outlet that cannot open, or a publisher that does not start, is recorded and the
        run goes on."""
        hw = self.protocol.hardware
        m = self.session.manifest
        meta = {"participant": str(m.get("participant", "")), "session_id": self.ids.session_id,
                "software_version": __version__, "protocol": self.protocol.name,
                "mode": self.mode,
                "hand": f"SoftHand id {hw.hand.id} at {self.ports[0] or hw.hand.url}",
                "sensors": f"FSR board at {self.ports[1] or hw.sensors.url}",
                "clock": "virtual (dry run)" if self.time.virtual else "monotonic"}
        self.ticks = Ring(pub.TICK, TICK_QUEUE, complete=pub.tick_complete)
        self.markers = Ring(pub.MARKER, MARKER_QUEUE)
        self.status = pub.Status()
        p = self.pylsl
        specs = (
            ("sensors", "Force", SENSOR_CHANNELS, hw.sensors.rate_hz, p.cf_float32,
             "FSR board"),
            ("hand", "Robot", HAND_CHANNELS, self.protocol.rate_hz, p.cf_int32, "SoftHand"),
            ("markers", "Markers", (("event", "", "Marker"),), p.IRREGULAR_RATE, p.cf_string,
             "handshake orchestrator"),
        )
        plan = pub.Plan(tuple((kind, self.ids.name(kind), type_, chans, float(rate), int(fmt),
                               self.ids.source_id(kind), {**meta, "device": device})
                              for kind, type_, chans, rate, fmt, device in specs),
                        self.time.offset, os.getpid(), self._outlet_factory)
        # a fresh interpreter, not a fork: a forked child would share the loop process's
        # memory copy-on-write, so the loop's first write to every page (and any garbage
        # collection) would fault and copy during the run
        ctx: Any = multiprocessing.get_context("spawn")
        try:
            self._proc = ctx.Process(target=pub.serve, name="lsl-publisher", daemon=True,
                                     args=(plan, self.ticks, self.markers, self.status))
            self._proc.start()
        except Exception as exc:  # noqa: BLE001 - no process, no streams: say so, go on
            self._fail(PUBLISHER, f"{type(exc).__name__}: {exc}", now=True)
            return
        pause = threading.Event()
        deadline = time.monotonic() + OPEN_TIMEOUT_S  # wall time: the run has not started
        while not self.status.flags[pub.READY] and self._proc.is_alive():
            if time.monotonic() > deadline:
                self._end_publisher()
                break
            pause.wait(0.01)
        if not self.status.flags[pub.READY]:
            self._fail(PUBLISHER, self._why_gone(), now=True)
            return
        self._alive = True
        for kind, _type, *_rest in specs:
            if self.status.row(kind)["state"] == pub.NOT_OPENED:
                self._fail(kind, self.status.error(kind), now=True)
            else:
                self.outlets[kind] = self.ids.name(kind)

    def _consumers(self) -> dict[str, bool]:
        return {k: bool(self.status.row(k)["consumers"]) and self._alive for k in self.outlets}

    def wait_for_consumers(self, seconds: float, tell: Callable[[str], None]) -> bool:
        """Before the run: wait up to ``seconds`` (wall time) for an inlet on every outlet."""
        if seconds <= 0 or not self.outlets:
            return True
        names = ", ".join(self.outlets.values())
        tell(f"waiting up to {seconds:g} s for an LSL inlet (LabRecorder) on {names} ...")
        pause = threading.Event()
        for _ in range(max(1, int(seconds / 0.05))):
            if all(self._consumers().values()):
                return True
            pause.wait(0.05)  # wall time on purpose: the run has not started
        missing = [self.outlets[k] for k, on in self._consumers().items() if not on]
        tell(f"no inlet yet on {', '.join(missing)}; going on (the streams stay open for late "
             "inlets; LabRecorder on this computer: see the loopback file in "
             "docs/lab-integration.md)")
        return False

    def start_markers(self) -> None:
        """From here on every journal line is also a marker (``lsl_started`` first)."""
        self.session.add_journal_listener(self._on_journal)
        self.session.journal(
            "lsl", "lsl_started", streams=dict(self.outlets),
            source_ids={k: self.ids.source_id(k) for k in self.outlets},
            lsl_offset_s=self.time.offset, virtual_clock=self.time.virtual,
            consumers=self._consumers())

    # ------------------------------------------------------------------ loop-side hooks
    @contextmanager
    def attach(self, orch: Any) -> Iterator[None]:
        """Tap the loop's per-tick callback (recorded rows -> the ring) and add the LSL
        warnings to the panel, for the length of the run."""
        loop = orch.loop
        inner = loop.on_tick
        last_seq = [None]
        publish = bool(self.outlets)  # listen-only: the tap just writes the inbox
        offer = self.ticks.offer if publish else None

        def tap(rec: Any) -> None:
            w = orch.writer
            before = w.rows if w is not None else -1
            inner(rec)
            if offer is not None and self._alive and w is not None and w.rows != before:
                inp = rec.inputs
                s = inp.sample
                new = s is not None and s.seq != last_seq[0]
                if new:
                    last_seq[0] = s.seq
                f1, f2, f3 = inp.fsr_n
                # the 10th value, the sample's time on the host clock, stamps the sensors
                if not offer((inp.t, new, f1, f2, f3, inp.F_h, rec.q_ref, inp.q_output,
                              inp.current_ma, s.t_sample if s is not None else inp.t)
                             ) and not self._drop_reported:
                    self._report_drop()
            if self.inbox:
                self.write_inbox()
            self.check()

        loop.on_tick = tap
        box = orch.box
        if box is not None:
            orch.box = _PanelBox(box, self)
        try:
            yield
        finally:
            loop.on_tick = inner
            if box is not None:
                orch.box = box

    def write_inbox(self) -> None:
        """Write the lines other threads queued (failures, external markers) to the journal;
        called from the loop's thread, which owns the journal while the run goes."""
        while self.inbox:
            source, event, details = self.inbox.popleft()
            self.session.journal(source, event, **details)

    def _on_journal(self, line: dict[str, Any]) -> None:
        if line["event"] in NOT_MARKED or not self._alive:
            return
        marker = dict(line)
        if line["event"] == "trial_started":
            self._controller[line.get("trial")] = line.get("controller")
        elif line["event"] == "trial_ended" and "controller" not in marker:
            marker["controller"] = self._controller.get(line.get("trial"))
        text = json.dumps(marker, default=str).encode()
        n = pub.MARKER_TEXT
        parts = [text[i:i + n] for i in range(0, len(text), n)] or [b""]
        records = [(line["t"], i < len(parts) - 1, len(part), part)
                   for i, part in enumerate(parts)]
        with self._marker_lock:  # one writer at a time: the ring has one writer's counter
            if not self.markers.offer_all(records) and not self._drop_reported:
                self._report_drop()

    def _report_drop(self) -> None:
        self._drop_reported = True
        self.inbox.append(("lsl", "lsl_samples_dropped",
                           {"dropped": self.ticks.dropped + self.markers.dropped,
                            "why": "the publisher fell behind the loop"}))
        self._warn("dropped", "LSL: the publisher fell behind; samples dropped")

    # ------------------------------------------------------------------ the publisher's status
    def check(self, *, now: bool = False) -> None:
        """Report (once each) the streams the publisher stopped and the publisher's own end;
        reads the shared status table at most every ``CHECK_S`` (wall time)."""
        t = time.monotonic()
        if self._proc is None or (not now and t - self._checked_at < CHECK_S):
            return
        self._checked_at = t
        for kind in (*self.outlets, PUBLISHER):
            if kind not in self._reported and self.status.row(kind)["state"] == pub.STOPPED:
                self._reported.add(kind)
                self._fail(kind, self.status.error(kind))
        if self._alive and not self._proc.is_alive() and not self.status.flags[pub.DONE]:
            self._alive = False
            if PUBLISHER not in self._reported:
                self._reported.add(PUBLISHER)
                self._fail(PUBLISHER, self._why_gone())

    def _why_gone(self) -> str:
        code = None if self._proc is None else self._proc.exitcode
        if code is None:
            return f"the publisher process did not start in {OPEN_TIMEOUT_S:g} s"
        return (f"the publisher process ended (killed by signal {-code})" if code < 0 else
                f"the publisher process ended (exit code {code})")

    def _fail(self, kind: str, error: str, now: bool = False) -> None:
        name = "LSL publisher process" if kind == PUBLISHER else self.ids.name(kind)
        effect = ("no more LSL samples or markers; the run goes on" if kind == PUBLISHER else
                  "this stream stopped; the run goes on")
        details = {"stream": name, "error": error, "effect": effect}
        if now:  # before the run: this thread owns the journal
            self.session.journal("lsl", "lsl_failed", **details)
        else:
            self.inbox.append(("lsl", "lsl_failed", details))
        self._warn(kind, f"LSL {name} stopped: {error}")

    def _warn(self, key: str, text: str) -> None:
        self._warnings = {**self._warnings, key: text}  # replaced whole: the display reads it

    @property
    def warnings(self) -> tuple[str, ...]:
        """The lines the panel shows (empty while all is well)."""
        self.check()
        return tuple(self._warnings.values())

    # ------------------------------------------------------------------ closing
    def counts(self) -> Counts:
        pushed = {k: int(self.status.row(k)["pushed"]) for k in self.outlets}
        failures = [f"{self.ids.name(k)}: {self.status.error(k)}" for k in self.outlets
                    if self.status.row(k)["state"] == pub.STOPPED]
        if PUBLISHER in self._reported:
            failures.append(f"LSL publisher process: {self._why_gone()}")
        return Counts(sensors=pushed.get("sensors", 0), hand=pushed.get("hand", 0),
                      markers=pushed.get("markers", 0),
                      dropped=self.ticks.dropped + self.markers.dropped, failures=failures)

    def close(self) -> None:
        """Stop marking, let the publisher push what is queued (and inlets take it) and
        close the outlets, and record what was sent."""
        self.session.remove_journal_listener(self._on_journal)
        self._stop.set()
        self.status.flags[pub.STOP] = 1
        if self._proc is not None:
            self._proc.join(timeout=CLOSE_TIMEOUT_S)
            if self._proc.is_alive():
                self._end_publisher()
                self._fail(PUBLISHER, f"the publisher did not finish in {CLOSE_TIMEOUT_S:g} s; "
                           "stopped", now=True)
                self._reported.add(PUBLISHER)
            self.check(now=True)
        self.write_inbox()
        c = self.counts()
        summary = {"sensors_samples": c.sensors, "hand_samples": c.hand,
                   "markers": c.markers, "dropped": c.dropped, "failures": c.failures}
        self.session.journal("lsl", "lsl_closed", **summary)
        runs = list(self.session.manifest.get("lsl", []))
        runs.append({"source_ids": {k: self.ids.source_id(k) for k in self.outlets},
                     "lsl_offset_s": self.time.offset, **summary})
        self.session.update_manifest(lsl=runs)
        self._alive = False
        for block in (self.ticks, self.markers, self.status):
            block.close()

    def _end_publisher(self) -> None:
        self._proc.terminate()
        self._proc.join(1.0)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(1.0)


class _PanelBox:
    """The snapshot box as the orchestrator writes it, adding the LSL warnings (if any) to
    each snapshot on the way to the display's box."""

    def __init__(self, inner: Any, streams: LabStreams) -> None:
        self._inner = inner
        self._streams = streams

    @property
    def value(self) -> Any:
        return self._inner.value

    @value.setter
    def value(self, snap: Any) -> None:
        extra = self._streams.warnings
        if extra:
            snap = replace(snap, warnings=(*snap.warnings, *extra))
        self._inner.value = snap
