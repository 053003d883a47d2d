"""The fixed-rate loop on the virtual clock: deadlines, missed ticks, every way out opens the hand.

The hand and board here are tiny in-test fakes of the hardware.base protocols (the emulators
are built in parallel); they record what reached the "wire".
"""

from __future__ import annotations

import math
import threading

import pytest

from hardware.base import DeviceLostError, HandLimits, HandState, SensorSample
from orchestrator.control.clock import MonotonicClock, VirtualClock
from orchestrator.control.controllers import PRESETS
from orchestrator.control.delay import DelayLine
from orchestrator.control.force_map import ForceMap
from orchestrator.control.loop import ControlLoop
from orchestrator.control.modes import ControllerMode, HoldPosition, OpenHand
from orchestrator.control.safety import SafetyEnvelope, SafetyLimits
from orchestrator.control.sensor_chain import SensorChain


class FakeHand:
    device, port = "SoftHand", "fake://hand"

    def __init__(self, clock, fail_at=None, current_ma=100):
        self.clock, self.fail_at, self.current_ma = clock, fail_at, current_ma
        self.sent: list[int] = []
        self.opens = 0
        self.q = 0

    def set_reference(self, q_ref):
        if self.fail_at is not None and len(self.sent) >= self.fail_at:
            raise DeviceLostError(self.device, self.port, "port vanished")
        self.sent.append(q_ref)
        self.q = q_ref

    def read_state(self):
        return HandState(self.q, self.current_ma, self.clock.now())

    def open(self):
        self.opens += 1
        self.q = 0

    @property
    def limits(self):
        return HandLimits(0, 19000)


class FakeBoard:
    """Frames at ``rate_hz`` on the clock; ``counts(t)`` gives the ADC counts; can go silent."""

    device, port = "FSR board", "fake://fsr"

    def __init__(self, clock, counts=lambda t: (0, 0, 0), rate_hz=100.0, silent_after=math.inf):
        self.clock, self.counts, self._rate = clock, counts, rate_hz
        self.silent_after = silent_after
        self._latest = None
        self._n = 0
        self.polls = 0

    def poll(self):
        self.polls += 1
        t = self.clock.now()
        while self._n / self._rate <= min(t, self.silent_after):
            ts = self._n / self._rate
            self._latest = SensorSample(tuple(self.counts(ts)), self._n, int(ts * 1e6), ts)
            self._n += 1

    def latest(self):
        return self._latest

    @property
    def rate_hz(self):
        return self._rate

    def heartbeat_age(self):
        return math.inf if self._latest is None else self.clock.now() - self._latest.host_time


def _loop(clock, hand, board, mode, limits=None, rate=100.0, on_tick=None, **kw):
    env = SafetyEnvelope(limits or SafetyLimits(), hand.limits)
    loop = ControlLoop(clock=clock, rate_hz=rate, hand=hand, board=board, chain=SensorChain(),
                       delay=DelayLine(0.12), envelope=env, mode=mode, on_tick=on_tick, **kw)
    return loop, env


def test_virtual_clock_ticks_on_absolute_deadlines_and_opens_at_the_end():
    clock = VirtualClock(10.0)
    hand, board = FakeHand(clock), FakeBoard(clock)
    times = []
    loop, _ = _loop(clock, hand, board, HoldPosition(5000),
                    on_tick=lambda r: times.append(r.inputs.t))
    res = loop.run(max_ticks=500)
    assert res.reason == "max ticks" and res.ticks == 500 and res.trip is None
    assert times == pytest.approx([10.0 + k / 100 for k in range(500)], abs=1e-9)
    assert loop.stats.missed == 0 and loop.stats.drift_s == pytest.approx(0.0, abs=1e-9)
    assert hand.sent[-1] == 5000 and hand.opens == 1
    assert board.polls == 500


def test_slow_ticks_skip_missed_deadlines_instead_of_bunching():
    clock = VirtualClock()

    recs = []

    def slow(rec):
        recs.append(rec)
        if 10 <= loop.stats.ticks < 13:
            clock.advance(0.035)  # 3.5 periods of extra work

    loop, _ = _loop(clock, FakeHand(clock), FakeBoard(clock), OpenHand(), on_tick=slow)
    loop.run(max_ticks=30)
    # ticks at 0.09, 0.12, 0.16 each overran 35 ms: deadlines 0.10-0.11, 0.13-0.15, 0.17-0.18
    # are skipped (2 + 3 + 2); the late ticks start on the next grid slot, none bunched.
    assert loop.stats.missed == 7 and loop.stats.ticks == 30
    assert loop.stats.late_ticks == 3
    assert max(loop.stats.lateness_s) == pytest.approx(0.03, abs=1e-9)  # raw, before skipping
    starts = [r.inputs.t for r in recs]
    assert min(b - a for a, b in zip(starts, starts[1:], strict=False)) >= 0.005 - 1e-9
    assert loop.stats.drift_s == pytest.approx(0.0, abs=1e-9)
    logged = [(round(t, 3), round(late, 3), n) for t, late, n in loop.stats.late_events]
    assert logged == [(0.125, 0.025, 2), (0.16, 0.03, 3), (0.195, 0.025, 2)]


def test_controller_mode_closes_on_the_delayed_force():
    clock = VirtualClock()
    hand = FakeHand(clock)
    board = FakeBoard(clock, counts=lambda t: (600, 600, 0) if t >= 0.5 else (0, 0, 0))
    recs = []
    mode = ControllerMode(PRESETS["C1"], ForceMap(), q0=9000)
    loop, _ = _loop(clock, hand, board, mode, on_tick=recs.append)
    loop.run(max_ticks=150)
    by_t = {round(r.inputs.t, 2): r for r in recs}
    assert by_t[0.55].inputs.contact and by_t[0.55].inputs.F_h_delayed == 0.0  # still delayed
    assert by_t[0.62].inputs.F_h_delayed == pytest.approx(by_t[0.55].inputs.F_h)
    assert by_t[0.4].q_ref == 0 and by_t[1.4].q_ref == int(ForceMap().q_ref(by_t[1.4].F_r, 9000))


def test_stop_from_another_thread_ends_the_run_and_opens():
    clock = MonotonicClock()
    hand = FakeHand(clock)
    loop, _ = _loop(clock, hand, FakeBoard(clock), HoldPosition(3000), rate=500.0)
    threading.Timer(0.1, loop.stop, args=("quit",)).start()
    res = loop.run()
    assert res.reason == "quit" and hand.opens == 1 and res.ticks > 10


def test_safety_trip_ends_run_with_zero_sent_and_hand_open():
    clock = VirtualClock()
    hand = FakeHand(clock, current_ma=900)
    loop, env = _loop(clock, hand, FakeBoard(clock), HoldPosition(8000))
    res = loop.run(max_ticks=100)
    assert res.trip is env.tripped and "current 900 mA" in res.reason and res.ticks == 1
    # the first command starts from open; the over-current read after it opens in the same tick
    assert hand.sent == [0, 0] and hand.opens == 1


def test_sensor_silence_trips_the_watchdog():
    clock = VirtualClock()
    hand = FakeHand(clock)
    loop, _ = _loop(clock, hand, FakeBoard(clock, silent_after=0.5), HoldPosition(100))
    res = loop.run(max_ticks=1000)
    watchdog = SafetyLimits().sensor_watchdog_s
    assert "heartbeat" in res.reason and hand.opens == 1
    assert 0.5 + watchdog <= res.trip.t <= 0.5 + watchdog + 0.02


def test_operator_trip_from_another_thread_latches_and_stops():
    clock = VirtualClock()
    hand = FakeHand(clock)

    def press_x(rec):
        if rec.inputs.t >= 0.2:
            with env.lock:
                env.trip("operator pressed x", "operator", clock.now())
                hand.open()

    loop, env = _loop(clock, hand, FakeBoard(clock), HoldPosition(4000), on_tick=press_x)
    res = loop.run(max_ticks=1000)
    # the loop sees a trip made during on_tick at once: no further tick is run
    assert res.trip.source == "operator" and res.ticks == 21
    assert hand.opens == 2  # the emergency path once, the loop once


def test_device_error_trips_names_device_and_opens():
    clock = VirtualClock()
    hand = FakeHand(clock, fail_at=5)
    loop, env = _loop(clock, hand, FakeBoard(clock), HoldPosition(1000))
    res = loop.run(max_ticks=100)
    assert "SoftHand on fake://hand" in res.reason and isinstance(res.error, DeviceLostError)
    assert env.tripped.source == "loop" and hand.opens == 1


def test_a_mode_that_raises_trips_the_envelope_naming_the_mode_and_where_with_its_traceback():
    class Broken:
        name = "broken"

        def step(self, inp):
            if inp.t > 0.05:
                raise RuntimeError("bug in mode")
            return HoldPosition(10).step(inp)

    clock = VirtualClock()
    hand = FakeHand(clock)
    loop, env = _loop(clock, hand, FakeBoard(clock), Broken())
    res = loop.run(max_ticks=100)  # a fault like any other: no exception escapes the loop
    assert hand.opens == 1 and res.trip is env.tripped and env.tripped.source == "safety"
    assert res.reason.startswith("safety: control mode broken raised RuntimeError in step at "
                                 "tests/test_control_loop.py:"), res.reason
    assert res.reason.endswith("in step: bug in mode")
    (line, trace), = loop.calls.failures
    assert line in res.reason and 'raise RuntimeError("bug in mode")' in trace


def test_keyboard_interrupt_opens_then_reraises():
    clock = VirtualClock()
    hand = FakeHand(clock)

    def ctrl_c(rec):
        if rec.inputs.t > 0.1:
            raise KeyboardInterrupt

    loop, env = _loop(clock, hand, FakeBoard(clock), HoldPosition(10), on_tick=ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        loop.run()
    assert hand.opens == 1 and env.tripped.source == "operator"


def test_set_mode_takes_effect_next_tick():
    clock = VirtualClock()
    hand = FakeHand(clock)

    def swap(rec):
        if rec.inputs.t == pytest.approx(0.5):
            loop.set_mode(OpenHand())

    loop, _ = _loop(clock, hand, FakeBoard(clock), HoldPosition(2000), on_tick=swap)
    loop.run(max_ticks=60)
    assert hand.sent[50] > 0 and hand.sent[51] == 0 and loop.mode.name == "open"
