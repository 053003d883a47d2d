"""The board's clock on the host's: micros() unwrapped across its 32-bit wrap, and the smallest
host-minus-board offset over a window recovering when each sample was taken, through a USB
path that only ever delays frames and a board crystal that drifts."""

from __future__ import annotations

import random

import pytest
from handshake_loadcell_board.board_clock import BoardClock
from handshake_loadcell_board.codec import T_MOD


def test_micros_is_carried_on_across_its_wrap_and_a_reset_starts_again() -> None:
    clock = BoardClock()
    assert [clock.unwrap(t) for t in (T_MOD - 10, T_MOD - 1, 5, 20)] == [
        T_MOD - 10, T_MOD - 1, T_MOD + 5, T_MOD + 20]
    clock.reset()
    assert clock.unwrap(7) == 7


def test_sample_times_are_found_within_a_quarter_millisecond_through_usb_delays() -> None:
    rng = random.Random(1)
    clock = BoardClock(window_s=2.0)
    boot, drift = 500.0, 100e-6  # the board's crystal runs 100 ppm fast
    worst = 0.0
    for n in range(80 * 30):  # 30 s at 80 Hz
        true_host = boot + n / 80
        board_us = round((true_host - boot) * (1 + drift) * 1e6)
        arrival = true_host + 0.0005 + rng.uniform(0.0, 0.004)  # 0.5..4.5 ms on the wire
        estimate = clock.add(board_us, arrival)
        if n >= 160:  # after the first window
            worst = max(worst, abs(estimate - true_host - 0.0005))
    assert worst < 0.00025


def test_the_window_must_be_positive() -> None:
    with pytest.raises(ValueError):
        BoardClock(window_s=0)
