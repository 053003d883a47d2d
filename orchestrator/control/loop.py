"""The fixed-rate control loop: one thread owns the hardware (docs/architecture.md,
"The path of one sample").

Deadlines are absolute (``t0 + k/rate``) so nothing drifts; a tick that starts after its next
deadline skips the deadlines it missed (counted, never bunched). On every way out -- normal
end, stop(), a trip, a device error, an exception, KeyboardInterrupt -- the hand is opened
before ``run`` returns or re-raises.
"""

from __future__ import annotations

import functools
import math
import threading
import time
from array import array
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from hardware.base import Clock, DeviceError, ForceReading, Hand, SensorBoard
from orchestrator.control.delay import DelayLine
from orchestrator.control.modes import Command, ControlMode, TickInputs
from orchestrator.control.plugin_calls import Calls, built_in
from orchestrator.control.record import TickRecord as TickRecord  # re-exported: its old home
from orchestrator.control.safety import SafetyEnvelope, Trip

if TYPE_CHECKING:  # a type only: the API builds on control/, never the other way
    from orchestrator.api.devices import ForceModel

# before the first frame: no force, no contact (a model is never asked about values it never sent)
_NO_READING = ForceReading((0.0, 0.0, 0.0), 0.0, False)
MAX_LATE_EVENTS = 10_000
MAX_LATENESS_SAMPLES = 1 << 19  # 4 MB; then every 2nd, 4th, ... tick, so a long run stays flat


@dataclass
class LoopResult:
    """How a run ended."""

    reason: str
    ticks: int
    trip: Trip | None
    error: BaseException | None = None


@dataclass
class LoopStats:
    """Timing of a run. ``lateness_s`` holds each tick's start minus the deadline it was
    waiting for (before any missed deadlines are skipped): every tick up to
    ``MAX_LATENESS_SAMPLES``, then an even thinning of the whole run (``lateness_stride``)."""

    ticks: int = 0
    late_ticks: int = 0  # started more than ``late_tolerance_s`` after the deadline
    missed: int = 0  # deadlines skipped because a tick started after the next one
    max_late_s: float = 0.0
    open_errors: int = 0
    drift_s: float = 0.0  # last tick's start minus its grid slot: grows if the loop drifts
    lateness_s: array[float] = field(default_factory=lambda: array("d"))
    lateness_stride: int = 1  # lateness_s keeps every stride-th tick (doubles when full)
    # (tick start, lateness, deadlines skipped) of each late tick, the first MAX_LATE_EVENTS
    late_events: list[tuple[float, float, int]] = field(default_factory=list)

    def percentile(self, p: float) -> float:
        """Lateness percentile in seconds (nan before the first tick)."""
        if not self.lateness_s:
            return math.nan
        return float(np.percentile(np.frombuffer(self.lateness_s, dtype=np.float64), p))


class ControlLoop:
    """Read sensors, check safety, run the active mode, command the hand, log -- at a fixed rate."""

    def __init__(
        self,
        *,
        clock: Clock,
        rate_hz: float,
        hand: Hand,
        board: SensorBoard,
        chain: ForceModel,  # the sensor kind's model (the FSR chain on the built-in board)
        delay: DelayLine,
        envelope: SafetyEnvelope,
        mode: ControlMode,
        on_tick: Callable[[TickRecord], None] | None = None,
        late_tolerance_s: float | None = None,
        reraise: bool = True,
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"loop rate must be > 0 Hz, got {rate_hz!r}")
        self.clock = clock
        self.rate_hz = float(rate_hz)
        self.period_s = 1.0 / self.rate_hz
        self.hand = hand
        self.board = board
        self.chain = chain
        self.delay = delay
        self.envelope = envelope
        self.on_tick = on_tick
        self.late_tolerance_s = (
            0.25 * self.period_s if late_tolerance_s is None else float(late_tolerance_s)
        )
        self.reraise = reraise
        self.stats = LoopStats()
        self.result: LoopResult | None = None
        self._mode = mode
        self._q_output = 0  # the hand state read last tick: modes and the envelope see it
        self._current_ma = 0  # until this tick's read, which follows the command
        self._next_mode: ControlMode | None = None
        self._stop_reason: str | None = None
        self._stop_lock = threading.Lock()
        # called with the next deadline just before each sleep: the idle slack where a
        # real-time run collects garbage (orchestrator.control.gc_pause); ``in_tick`` is True
        # from a tick's start to its end, so a test can prove nothing ran inside one
        self.idle: Callable[[float], None] | None = None
        self.in_tick = False
        self.tick_started = 0.0  # when the running tick began (the tick watchdog reads it)
        # each mode's step is timed on the wall clock (plugin_calls.Calls); the run's own
        # hooks use the same record, so the watchdog sees any call into outside code
        self.calls = Calls(envelope.limits.sensor_watchdog_s)
        # the sensor kind's model runs every tick: a plug-in's through ``calls`` (a raise names
        # its package, a stall is timed), the built-in FSR chain directly (it is pure and ours;
        # a raise there ends the run through the loop's own error path, in one line too)
        self._evaluate: Callable[[Sequence[int]], ForceReading] = (
            chain.evaluate if built_in(chain) else
            functools.partial(self.calls.call, chain, "evaluate", chain.evaluate))
        self.stop_requested_at: float | None = None  # wall clock, when stop() was first called
        # stamps the guardian's heartbeat at each tick's start (control.guardian_link)
        self.beat: Callable[[], None] | None = None

    @property
    def mode(self) -> ControlMode:
        """The mode the last tick ran."""
        return self._mode

    @property
    def mode_name(self) -> str:
        """The running mode's name (for the tick watchdog's message)."""
        return str(getattr(self._mode, "name", type(self._mode).__name__))

    def set_mode(self, mode: ControlMode) -> None:
        """Swap the active mode; takes effect at the next tick. Safe from any thread."""
        self._next_mode = mode

    def stop(self, reason: str) -> None:
        """Ask the loop to end after the current tick (first reason wins). Thread-safe."""
        with self._stop_lock:
            if self._stop_reason is None:
                self._stop_reason = reason
                self.stop_requested_at = time.monotonic()

    # ------------------------------------------------------------------------------------
    def run(self, *, max_ticks: int | None = None) -> LoopResult:
        """Run until stop(), a trip, an error or ``max_ticks``; the hand is open on return."""
        clock, st, rate = self.clock, self.stats, self.rate_hz
        k = 0
        t0 = clock.now()
        last_seq: int | None = None
        reason = "max ticks"
        error: BaseException | None = None
        try:
            while True:
                if self._stop_reason is not None:
                    reason = self._stop_reason
                    break
                if max_ticks is not None and st.ticks >= max_ticks:
                    break
                deadline = t0 + k / rate
                if self.idle is not None:
                    self.idle(deadline)
                clock.sleep_until(deadline)
                now = clock.now()
                if self.beat is not None:
                    self.beat()
                self.tick_started = now
                self.in_tick = True
                late = now - deadline  # recorded raw: a stall shows in full
                skipped = 0
                if late >= self.period_s:  # skip what we missed instead of bunching ticks
                    k_now = math.floor((now - t0) * rate + 1e-9)
                    if k_now > k:
                        skipped = k_now - k
                        st.missed += skipped
                        k = k_now
                st.drift_s = now - (t0 + k / rate)
                k += 1
                st.ticks += 1
                if st.ticks % st.lateness_stride == 0:
                    st.lateness_s.append(late)
                    if len(st.lateness_s) >= MAX_LATENESS_SAMPLES:
                        del st.lateness_s[1::2]  # thin evenly: percentiles still span the run
                        st.lateness_stride *= 2
                if late > st.max_late_s:
                    st.max_late_s = late
                if late > self.late_tolerance_s:
                    st.late_ticks += 1
                    if len(st.late_events) < MAX_LATE_EVENTS:
                        st.late_events.append((now, late, skipped))
                if self._next_mode is not None:
                    self._mode, self._next_mode = self._next_mode, None
                try:
                    last_seq, trip = self._tick(now, late, last_seq)
                except DeviceError as exc:
                    why = f"{exc.device} on {exc.port} failed: {exc.detail}"
                    self.envelope.trip(why, "loop", now)
                    reason, error = why, exc
                    break
                finally:
                    self.in_tick = False
                if trip is not None:
                    reason = f"{trip.source}: {trip.reason}"
                    break
        except KeyboardInterrupt:
            self.envelope.trip("interrupted (Ctrl-C)", "operator", clock.now())
            self._open()
            self.result = LoopResult("interrupted", st.ticks, self.envelope.tripped)
            raise
        except BaseException as exc:  # a mode or on_tick failed: open, record, re-raise
            self.envelope.trip(f"{type(exc).__name__}: {exc}", "loop", clock.now())
            self._open()
            self.result = LoopResult(
                f"error: {type(exc).__name__}: {exc}", st.ticks, self.envelope.tripped, exc
            )
            if self.reraise:
                raise
            return self.result
        self._open()
        self.result = LoopResult(reason, st.ticks, self.envelope.tripped, error)
        return self.result

    def _tick(
        self, now: float, late: float, last_seq: int | None
    ) -> tuple[int | None, Trip | None]:
        board, env = self.board, self.envelope
        board.poll()  # cheap no-op when the board has its own reader thread
        sample = board.latest()
        reading = self._evaluate(sample.raw) if sample is not None else _NO_READING
        if sample is not None and sample.seq != last_seq:
            # when the board took it (on the host clock, after the clock fit), so late or
            # uneven frames are delayed correctly
            self.delay.push(sample.t_sample, reading.F_h)
            last_seq = sample.seq
        inputs = TickInputs(
            now,
            sample,
            reading.fsr_n,
            reading.F_h,
            self.delay.value_at(now),
            reading.contact,
            self._q_output,
            self._current_ma,
        )
        # Sensors, then the command, then the hand's state: the command a frame causes goes out
        # without waiting for the hand's round trip (bench/latency.py), and the state read right
        # after it is checked at once (an over-current opens the hand in this same tick).
        trip = env.check(inputs, board.heartbeat_age())
        if trip is not None:
            wanted = Command(0.0)
        else:
            # timed on the wall clock, on every clock: an overrun is a faulted command
            wanted = self.calls.step(self._mode, inputs)
        if self.beat is not None:  # again just before the command: a process stopped in
            self.beat()  # this tick must not close a hand the guardian opened meanwhile
        with env.lock:
            q = env.command(wanted, now)
            self.hand.set_reference(q)
        state = self.hand.read_state()
        inputs.q_output = self._q_output = state.q_output
        inputs.current_ma = self._current_ma = state.current_ma
        inputs.motors = state.motors
        if trip is None and env.check(inputs, board.heartbeat_age()) is not None:
            with env.lock:
                q = env.command(Command(0.0), now)
                self.hand.set_reference(q)
        trip = env.tripped
        if self.on_tick is not None:
            self.on_tick(TickRecord(inputs, q, wanted.F_r, trip, late))
            # on_tick may clear a trip it handled (a sensor loss suspends the trial, the hand
            # already open): the loop then goes on
            trip = env.tripped
        return last_seq, trip

    def _open(self) -> None:
        """Open the hand; failures are swallowed and counted (we are already on the way out)."""
        got = self.envelope.lock.acquire(timeout=1.0)  # never let a stuck holder keep it closed
        try:
            self.hand.open()
        except Exception:  # noqa: BLE001 - counted; the caller reports why the run ended
            self.stats.open_errors += 1
        finally:
            if got:
                self.envelope.lock.release()
