"""Lab Streaming Layer outlets for a run: ``<prefix>-sensors``, ``<prefix>-hand`` and
``<prefix>-markers`` (docs/lab-integration.md says what each carries).

The control loop's one thread owns the hardware and must never wait on LSL. So the loop's
only work per tick is to put one small tuple in a bounded deque (``offer``: no lock, no
wake-up; when the deque is full the sample is dropped and counted). A publisher thread of its
own drains the deques every few milliseconds and pushes chunks; liblsl's push itself never
waits for a consumer. A failure of liblsl (an outlet that cannot open, a push that raises) is
reported once -- in the journal, written from the loop's thread, and on the panel -- and the
run goes on without that stream.

Time stamps are the row's ``t`` for the hand and, for the sensors, the sample's own time on
the host clock (the row's ``t_sample_s``: the board's clock through the clock fit), mapped onto
``pylsl.local_clock()`` by one offset measured when the outlets open: ``lsl = t + offset``. On
the real rig both clocks are the host's monotonic clock. On a virtual-clock dry run the
offset fixes virtual time 0 of the run to the LSL time of the run's start, so a dry run's
streams are as regular as its rows, but run ahead of the wall clock.
"""

from __future__ import annotations

import json
import threading
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from orchestrator import __version__

PIP_HINT = "pip install 'handshake-orchestrator[lsl]'  (in a checkout: pip install pylsl)"
TICK_QUEUE = 8192  # samples: 80 s of a 100 Hz loop the publisher could fall behind by
MARKER_QUEUE = 4096
POLL_S = 0.02  # the publisher wakes this often (a marker reaches the network within it):
# seldom enough that its wake-ups cost the loop nothing measurable (bench/lsl.py)
LINGER_S = 0.5  # after the last push, before the outlets close: lets inlets take the tail
SENSOR_CHANNELS = (("FSR1", "N", "Force"), ("FSR2", "N", "Force"), ("FSR3", "N", "Force"),
                   ("F_h", "N", "Force"))
HAND_CHANNELS = (("q_ref", "ticks", "Position"), ("q_output", "ticks", "Position"),
                 ("current_mA", "mA", "Current"))
NOT_MARKED = frozenset({"external_marker", "lsl_closed"})  # journal events not sent back out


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


class Bounded:
    """A bounded queue for one producer that never blocks: ``offer`` drops and counts when
    full. (``queue.Queue`` takes a lock and wakes the consumer on every put: a cost in the
    tick this one does not have.)"""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.items: deque[Any] = deque()
        self.dropped = 0

    def offer(self, item: Any) -> bool:
        """Append ``item``, or count it as dropped when the queue is full."""
        if len(self.items) >= self.capacity:
            self.dropped += 1
            return False
        self.items.append(item)
        return True

    def take(self) -> list[Any]:
        """Everything queued so far, oldest first."""
        out = []
        pop = self.items.popleft
        while self.items:
            out.append(pop())
        return out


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


def _stream_info(pylsl: Any, ids: StreamIds, kind: str, type_: str,
                 channels: tuple[tuple[str, str, str], ...], rate: float, fmt: Any,
                 meta: dict[str, str]) -> Any:
    """A StreamInfo with the XDF ``desc``: channels (label, unit, type), device, session."""
    info = pylsl.StreamInfo(ids.name(kind), type_, len(channels), rate, fmt,
                            ids.source_id(kind))
    desc = info.desc()
    chans = desc.append_child("channels")
    for label, unit, ctype in channels:
        ch = chans.append_child("channel")
        ch.append_child_value("label", label)
        ch.append_child_value("unit", unit)
        ch.append_child_value("type", ctype)
    acq = desc.append_child("acquisition")
    acq.append_child_value("manufacturer", "handshake")
    acq.append_child_value("model", meta["device"])
    for key in ("participant", "session_id", "software_version", "protocol", "mode",
                "hand", "sensors", "clock"):
        desc.append_child_value(key, meta.get(key, ""))
    return info


@dataclass
class _Outlet:
    name: str
    outlet: Any
    pushed: int = 0
    failed: str | None = None


@dataclass
class Counts:
    """What the streams carried, for the journal and the manifest."""

    sensors: int = 0
    hand: int = 0
    markers: int = 0
    dropped: int = 0
    failures: list[str] = field(default_factory=list)


class LabStreams:
    """The three outlets of one run, their publisher thread, and the loop-side hooks."""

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
        self._make_outlet = outlet_factory or pylsl.StreamOutlet
        self.ticks = Bounded(TICK_QUEUE)
        self.markers = Bounded(MARKER_QUEUE)
        self.inbox: deque[tuple[str, str, dict[str, Any]]] = deque()  # journal lines to write
        self._warnings: dict[str, str] = {}  # one panel line per kind of trouble
        self.time = TimeBase.measure(clock, pylsl.local_clock)
        self.outlets: dict[str, _Outlet] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._drop_reported = False
        self._controller: dict[Any, str | None] = {}  # trial -> its controller

    # ------------------------------------------------------------------ opening
    def open(self) -> None:
        """Open the outlets (a failure is recorded, the run goes on), start the publisher."""
        hw = self.protocol.hardware
        m = self.session.manifest
        meta = {"participant": str(m.get("participant", "")), "session_id": self.ids.session_id,
                "software_version": __version__, "protocol": self.protocol.name,
                "mode": self.mode,
                "hand": f"SoftHand id {hw.hand.id} at {self.ports[0] or hw.hand.url}",
                "sensors": f"FSR board at {self.ports[1] or hw.sensors.url}",
                "clock": "virtual (dry run)" if self.time.virtual else "monotonic"}
        p = self.pylsl
        specs = (
            ("sensors", "Force", SENSOR_CHANNELS, hw.sensors.rate_hz, p.cf_float32,
             "FSR board"),
            ("hand", "Robot", HAND_CHANNELS, self.protocol.rate_hz, p.cf_int32, "SoftHand"),
            ("markers", "Markers", (("event", "", "Marker"),), p.IRREGULAR_RATE, p.cf_string,
             "handshake orchestrator"),
        )
        for kind, type_, chans, rate, fmt, device in specs:
            try:
                info = _stream_info(p, self.ids, kind, type_, chans, rate, fmt,
                                    {**meta, "device": device})
                self.outlets[kind] = _Outlet(info.name(), self._make_outlet(info))
            except Exception as exc:  # noqa: BLE001 - liblsl or the network: report, go on
                self._fail(kind, exc, now=True)
        self._thread = threading.Thread(target=self._publish_loop, name="lsl-publisher",
                                        daemon=True)
        self._thread.start()

    def wait_for_consumers(self, seconds: float, tell: Callable[[str], None]) -> bool:
        """Before the run: wait up to ``seconds`` (wall time) for an inlet on every outlet."""
        if seconds <= 0 or not self.outlets:
            return True
        names = ", ".join(o.name for o in self.outlets.values())
        tell(f"waiting up to {seconds:g} s for an LSL inlet (LabRecorder) on {names} ...")
        pause = threading.Event()
        for _ in range(max(1, int(seconds / 0.05))):
            if all(_has_consumers(o) for o in self.outlets.values()):
                return True
            pause.wait(0.05)  # wall time on purpose: the run has not started
        tell("no inlet on every stream yet; going on (streams are open for late inlets)")
        return False

    def start_markers(self) -> None:
        """From here on every journal line is also a marker (``lsl_started`` first)."""
        self.session.add_journal_listener(self._on_journal)
        self.session.journal(
            "lsl", "lsl_started", streams={k: o.name for k, o in self.outlets.items()},
            source_ids={k: self.ids.source_id(k) for k in self.outlets},
            lsl_offset_s=self.time.offset, virtual_clock=self.time.virtual,
            consumers={k: _has_consumers(o) for k, o in self.outlets.items()})

    # ------------------------------------------------------------------ loop-side hooks
    @contextmanager
    def attach(self, orch: Any) -> Iterator[None]:
        """Tap the loop's per-tick callback (recorded rows -> the queue) and add the LSL
        warnings to the panel, for the length of the run."""
        loop = orch.loop
        inner = loop.on_tick
        last_seq = [None]
        offer = self.ticks.offer
        publish = bool(self.outlets)  # listen-only: the tap just writes the inbox

        def tap(rec: Any) -> None:
            w = orch.writer
            before = w.rows if w is not None else -1
            inner(rec)
            if publish and w is not None and w.rows != before:  # the row went to the CSV
                inp = rec.inputs
                s = inp.sample
                new = s is not None and s.seq != last_seq[0]
                if new:
                    last_seq[0] = s.seq
                f1, f2, f3 = inp.fsr_n
                offer((inp.t, new, f1, f2, f3, inp.F_h, rec.q_ref, inp.q_output,
                       inp.current_ma, s.t_sample if s is not None else inp.t))
            if self.inbox:
                self.write_inbox()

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
        if line["event"] in NOT_MARKED:
            return
        marker = dict(line)
        if line["event"] == "trial_started":
            self._controller[line.get("trial")] = line.get("controller")
        elif line["event"] == "trial_ended" and "controller" not in marker:
            marker["controller"] = self._controller.get(line.get("trial"))
        self.markers.offer((line["t"], json.dumps(marker, default=str)))

    # ------------------------------------------------------------------ publisher thread
    def _publish_loop(self) -> None:
        while True:
            stopping = self._stop.wait(POLL_S)
            try:
                self._push_pending()
            except Exception as exc:  # noqa: BLE001 - never let the thread die silently
                self._fail("publisher", exc)
            if stopping and not self.ticks.items and not self.markers.items:
                return

    def _push_pending(self) -> None:
        rows = self.ticks.take()
        if self.ticks.dropped and not self._drop_reported:
            self._drop_reported = True
            self.inbox.append(("lsl", "lsl_samples_dropped",
                               {"dropped": self.ticks.dropped,
                                "why": "the publisher fell behind the loop"}))
            self._warn("dropped", "LSL: the publisher fell behind; samples dropped")
        if rows:  # one numpy pass: the least time holding the interpreter lock
            a = np.array(rows, dtype=np.float64)
            stamps = a[:, 0] + self.time.offset
            self._push("hand", a[:, 6:9].astype(np.int32), stamps.tolist())
            new = a[:, 1] != 0
            if new.any():
                sampled = a[new, 9] + self.time.offset  # when the board took each sample
                self._push("sensors", a[new, 2:6].astype(np.float32), sampled.tolist())
        for t, text in self.markers.take():
            self._push("markers", [text], self.time.to_lsl(t))

    def _push(self, kind: str, data: Any, stamps: Any) -> None:
        o = self.outlets.get(kind)
        if o is None or o.failed is not None:
            return
        try:
            if kind == "markers":
                o.outlet.push_sample(data, stamps)
                o.pushed += 1
            else:
                o.outlet.push_chunk(data, stamps)
                o.pushed += len(data)
        except Exception as exc:  # noqa: BLE001 - liblsl or the network: report once, go on
            o.failed = f"{type(exc).__name__}: {exc}"
            self._fail(kind, exc)

    def _fail(self, kind: str, exc: BaseException, now: bool = False) -> None:
        name = self.ids.name(kind)
        error = f"{type(exc).__name__}: {exc}"
        details = {"stream": name, "error": error, "effect": "this stream stopped; the run goes on"}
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
        return tuple(self._warnings.values())

    # ------------------------------------------------------------------ closing
    def counts(self) -> Counts:
        o = self.outlets
        return Counts(sensors=o["sensors"].pushed if "sensors" in o else 0,
                      hand=o["hand"].pushed if "hand" in o else 0,
                      markers=o["markers"].pushed if "markers" in o else 0,
                      dropped=self.ticks.dropped + self.markers.dropped,
                      failures=[f"{x.name}: {x.failed}" for x in o.values() if x.failed])

    def close(self) -> None:
        """Stop marking, push what is queued, let inlets take it, close the outlets, and
        record what was sent."""
        self.session.remove_journal_listener(self._on_journal)
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if any(_has_consumers(o) for o in self.outlets.values()):
            threading.Event().wait(LINGER_S)  # wall time: the run is over
        self.write_inbox()
        c = self.counts()
        summary = {"sensors_samples": c.sensors, "hand_samples": c.hand,
                   "markers": c.markers, "dropped": c.dropped, "failures": c.failures}
        self.session.journal("lsl", "lsl_closed", **summary)
        runs = list(self.session.manifest.get("lsl", []))
        runs.append({"source_ids": {k: self.ids.source_id(k) for k in self.outlets},
                     "lsl_offset_s": self.time.offset, **summary})
        self.session.update_manifest(lsl=runs)
        self.outlets.clear()  # liblsl closes an outlet when its last reference goes


def _has_consumers(o: _Outlet) -> bool:
    try:
        return bool(o.outlet.have_consumers())
    except Exception:  # noqa: BLE001 - a broken outlet has no consumers
        return False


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
