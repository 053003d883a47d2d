"""The tick watchdog opens the hand while a tick is stuck, from outside the loop's thread,
once. On a virtual clock (which moves only when the loop sleeps) the tick is not timed, but
a call into a mode or a hook is, on the wall clock; and a loop asked to stop that does not
return within the grace is handed to ``on_stuck``."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from orchestrator.control.clock import MonotonicClock, VirtualClock
from orchestrator.control.plugin_calls import Calls
from orchestrator.control.stall_watch import StallWatch


@dataclass
class Loop:
    in_tick: bool = False
    tick_started: float = 0.0
    mode_name: str = "C2"
    calls: Calls | None = None
    stop_requested_at: float | None = None


class Spinner:
    name = "spinner"


def test_a_tick_stuck_past_the_limit_fires_once_while_it_is_still_stuck() -> None:
    clock = MonotonicClock()
    loop = Loop(True, clock.now())
    fired: list[tuple[str, float]] = []
    with StallWatch(loop, clock, 0.1, lambda why: fired.append((why, clock.now()))) as watch:
        time.sleep(0.4)  # the stuck tick: the loop never returns from it meanwhile
    assert len(fired) == 1 and fired[0][0] == watch.fired
    assert fired[0][0].startswith("control mode C2 stuck in one tick for 0.1")
    assert 0.1 < fired[0][1] - loop.tick_started < 0.2


def test_ticks_that_end_in_time_never_fire() -> None:
    clock = MonotonicClock()
    loop = Loop()
    fired: list[str] = []
    with StallWatch(loop, clock, 0.05, fired.append):
        end = clock.now() + 0.3
        while clock.now() < end:  # 5 ms ticks, each well inside the limit
            loop.tick_started, loop.in_tick = clock.now(), True
            time.sleep(0.005)
            loop.in_tick = False
            time.sleep(0.001)
    assert fired == []


def test_a_virtual_clock_never_times_the_tick_itself() -> None:
    loop = Loop(True, 0.0)
    clock = VirtualClock()
    with StallWatch(loop, clock, 0.01, lambda why: None) as watch:
        clock.advance(10.0)
        time.sleep(0.05)
    assert watch.fired is None


def test_on_a_virtual_clock_a_call_past_its_wall_clock_bound_fires_naming_where_it_is() -> None:
    calls = Calls(0.05)
    loop = Loop(True, 0.0, calls=calls)
    fired: list[str] = []
    done = threading.Event()

    def stuck_thread() -> None:
        calls.enter(Spinner(), "step")
        done.wait(2.0)  # a step that does not return while the watchdog looks
        calls.current = None

    t = threading.Thread(target=stuck_thread)
    with StallWatch(loop, VirtualClock(), 0.05, fired.append):
        t.start()
        time.sleep(0.3)
    done.set()
    t.join()
    assert len(fired) == 1, fired
    assert fired[0].startswith("control mode spinner stuck in step for 0.0"), fired
    assert "in stuck_thread" in fired[0]  # the stuck thread's own frame
    assert calls.failures and "Stack of the stuck thread" in calls.failures[0][1]


def test_a_loop_that_does_not_stop_within_the_grace_is_handed_to_on_stuck_once() -> None:
    loop = Loop(stop_requested_at=time.monotonic())
    stuck: list[float] = []
    with StallWatch(loop, VirtualClock(), 0.25, lambda why: None,
                    lambda why: stuck.append(time.monotonic()), grace_s=0.1):
        time.sleep(0.4)
    assert len(stuck) == 1
    assert 0.1 < stuck[0] - (loop.stop_requested_at or 0) < 0.2


def test_a_loop_that_stops_in_time_is_never_handed_over() -> None:
    loop = Loop()
    stuck: list[str] = []
    with StallWatch(loop, VirtualClock(), 0.25, lambda why: None, stuck.append, grace_s=0.1):
        loop.stop_requested_at = time.monotonic()
        time.sleep(0.02)  # the loop returns: the with block ends
    time.sleep(0.2)
    assert stuck == []


def test_under_a_real_time_loop_the_watchdog_runs_above_it() -> None:
    import os
    import threading

    import pytest

    from orchestrator.control import realtime as rt

    seen: dict[str, tuple[int, int]] = {}

    def loop_thread() -> None:
        try:
            rt.set_fifo(0, 10)
        except OSError as exc:
            seen["refused"] = (0, exc.errno or 0)
            return
        watch = StallWatch(Loop(), MonotonicClock(), 0.2, lambda why: None)
        with watch:
            time.sleep(0.1)  # the watchdog thread has set itself by now
            tid = watch._thread.native_id if watch._thread else None
            assert tid is not None
            seen["watchdog"] = (os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)

    t = threading.Thread(target=loop_thread)
    t.start()
    t.join()
    if "refused" in seen:
        pytest.skip("SCHED_FIFO refused here (no CAP_SYS_NICE or rtprio limit 0)")
    assert seen["watchdog"] == (os.SCHED_FIFO, 11)


def test_a_loop_that_comes_back_after_the_hand_over_waits_for_the_watchdog_to_end_the_run(
) -> None:
    loop = Loop(stop_requested_at=time.monotonic())
    events: list[tuple[str, float]] = []

    def on_stuck(why: str) -> None:
        events.append(("watchdog starts the end", time.monotonic()))
        time.sleep(0.2)  # writing the session's end
        events.append(("watchdog wrote the end", time.monotonic()))

    with StallWatch(loop, VirtualClock(), 0.25, lambda why: None, on_stuck, grace_s=0.05):
        time.sleep(0.15)  # the loop's thread comes back while the watchdog is writing
    events.append(("loop thread goes on", time.monotonic()))
    assert [e for e, _ in events] == ["watchdog starts the end", "watchdog wrote the end",
                                      "loop thread goes on"]
