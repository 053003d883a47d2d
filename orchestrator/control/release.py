"""Releasing the participant at the end of every run: open the hand, wait on the clock
until it reports itself open, then switch the motor off; when the hand has failed, reconnect
for a while and send the open again. The one path every way out of a run takes."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from hardware.base import Clock, DeviceError, Hand

OPEN_WAIT_S = 2.0  # how long the end of a run waits for the hand to report itself open
OPEN_Q = 500  # ticks: "open enough" to deactivate the motor
RECONNECT_S = 2.0  # after a hand fault, how long the end of a run tries to reconnect
RECONNECT_EVERY_S = 0.25

Note = Callable[..., None]  # note(source, event, **details): the run's journal


def open_and_release(hand: Hand, clock: Clock, note: Note) -> bool:
    """Open the hand and wait until it says it is open; then deactivate. When the hand fails
    (port lost, no answer), reconnect and send the open again. True once it reported open."""
    opened = False
    try:
        opened = open_and_wait(hand, clock)
    except DeviceError as exc:
        note("safety", "open_failed", error=str(exc))
        opened = reconnect_and_open(hand, clock, note)
    try:
        hand.deactivate()
    except DeviceError:
        pass
    return opened


def reconnect_and_open(hand: Hand, clock: Clock, note: Note) -> bool:
    """Reconnect for up to RECONNECT_S on the clock (a re-plugged USB adapter takes about a
    second to come back) and send the open again."""
    deadline = clock.now() + RECONNECT_S
    attempts = 0
    while True:
        attempts += 1
        try:
            hand.connect()
            opened = open_and_wait(hand, clock)
        except DeviceError as again:
            if clock.now() + RECONNECT_EVERY_S > deadline:
                note("safety", "reconnect_failed", error=str(again), attempts=attempts)
                return False
            clock.sleep_until(clock.now() + RECONNECT_EVERY_S)
            continue
        note("safety", "reconnected_and_opened", hand_open=opened, attempts=attempts)
        return opened


def open_and_wait(hand: Any, clock: Clock) -> bool:
    """Send open, wait up to OPEN_WAIT_S for the hand to be below OPEN_Q, send open again."""
    hand.open()
    deadline = clock.now() + OPEN_WAIT_S
    opened = False
    while clock.now() < deadline:
        if hand.read_state().q_output <= OPEN_Q:
            opened = True
            break
        clock.sleep_until(clock.now() + 0.01)
    hand.open()
    return opened
