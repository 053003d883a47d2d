"""The end of every run releases the participant: the hand is opened and waited for on the
clock, then switched off; a hand whose port has gone is reconnected and opened again, or the
failure is journaled — tested against the emulated hand through the production driver."""

from __future__ import annotations

import threading

from hardware.qb.driver import SoftHand
from hardware.sim import faults
from hardware.urls import register
from orchestrator.control.clock import MonotonicClock
from orchestrator.control.release import OPEN_Q, RECONNECT_S, open_and_release


def _closed_hand(url: str, clock: MonotonicClock) -> SoftHand:
    hand = SoftHand(url, clock=clock)
    hand.connect()
    hand.activate()
    hand.set_reference(9000)
    clock.sleep_until(clock.now() + 0.4)
    assert hand.read_state().q_output > OPEN_Q
    return hand


def test_the_hand_is_opened_waited_for_and_switched_off() -> None:
    register()
    clock = MonotonicClock()
    hand = _closed_hand("qbsim://?speed=60000", clock)
    notes: list[tuple] = []
    assert open_and_release(hand, clock, lambda *a, **k: notes.append((a, k))) is True
    assert hand.read_state().q_output <= OPEN_Q
    assert hand._ser.emulator.active is False and notes == []  # the device's own state
    hand.close()


def test_a_port_that_comes_back_is_reconnected_and_the_open_sent_again() -> None:
    register()
    clock = MonotonicClock()
    plan = faults.FaultPlan("qbsim://?speed=60000", clock)
    hand = _closed_hand(faults.register("release-replug", plan), clock)
    plan.vanish()
    clock_at = clock.now()
    notes: list[tuple] = []
    threading.Timer(0.5, plan.replug).start()  # the USB adapter comes back half a second later
    opened = open_and_release(hand, clock, lambda *a, **k: notes.append((a, k)))
    events = [a[1] for a, _ in notes]
    assert events == ["open_failed", "reconnected_and_opened"], events
    assert opened is True and clock.now() - clock_at <= RECONNECT_S + 1.0
    faults.unregister("release-replug")


def test_a_port_gone_for_good_is_journaled_after_the_reconnect_window() -> None:
    register()
    clock = MonotonicClock()
    plan = faults.FaultPlan("qbsim://?speed=60000", clock)
    hand = _closed_hand(faults.register("release-gone", plan), clock)
    plan.vanish()
    notes: list[tuple] = []
    t0 = clock.now()
    assert open_and_release(hand, clock, lambda *a, **k: notes.append((a, k))) is False
    events = [a[1] for a, _ in notes]
    assert events[0] == "open_failed" and events[-1] == "reconnect_failed"
    assert RECONNECT_S - 0.3 <= clock.now() - t0 <= RECONNECT_S + 1.0
    faults.unregister("release-gone")
