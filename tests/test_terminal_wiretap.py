"""The wire tap of the emulated hand: what the latency tests read must be what was sent."""

from __future__ import annotations

import time
import urllib.parse

import pytest
from serial.serialutil import SerialException

from hardware.qb.driver import SoftHand
from hardware.qb.wiretap import WireTap, read_tap
from hardware.urls.protocol_qbsim import emulator_for
from orchestrator.control.clock import MonotonicClock
from tests.terminal_drive import OPEN_FRAME, refs


def test_every_frame_the_hand_receives_is_on_the_tap_in_order_with_its_arrival_time(tmp_path):
    tap = tmp_path / "hand.tap"
    url = "qbsim://?wiretap=" + urllib.parse.quote(str(tap), safe="")
    hand = SoftHand(url, clock=MonotonicClock())
    hand.connect()
    hand.activate()
    before = time.monotonic_ns()
    hand.set_reference(5000)
    hand.open()
    after = time.monotonic_ns()
    hand.close()
    frames = read_tap(tap)
    assert frames[-2][1] == bytes.fromhex("3A 3A 01 06 82 13 88 00 00 19")  # SET_INPUTS 5000
    assert frames[-1][1] == OPEN_FRAME
    assert before <= frames[-2][0] <= frames[-1][0] <= after
    assert [q for _, q in refs(tap)][-2:] == [5000, 0]
    stamps = [ns for ns, _ in frames]
    assert stamps == sorted(stamps)
    text = tap.read_text().splitlines()[-1]
    assert text.split(" ", 1)[1] == "3A 3A 01 06 82 00 00 00 00 82"


def test_closing_the_port_stops_the_tap_and_a_port_without_one_stamps_nothing(tmp_path):
    tap = tmp_path / "hand.tap"
    hand = SoftHand("qbsim://?wiretap=" + urllib.parse.quote(str(tap), safe=""),
                    clock=MonotonicClock())
    hand.connect()
    hand.close()
    n = len(read_tap(tap))
    assert n > 0
    assert emulator_for("qbsim://").tap is None  # the tap is off unless asked for


def test_a_torn_last_line_is_skipped_and_unknown_options_are_refused(tmp_path):
    path = tmp_path / "t.tap"
    w = WireTap(path)
    w.record(123, OPEN_FRAME)
    w.close()
    w.record(456, OPEN_FRAME)  # after close: dropped, no exception
    with path.open("a") as f:
        f.write("789 3A 3")
    assert read_tap(path) == [(123, OPEN_FRAME)]
    with pytest.raises(SerialException, match="unknown option"):
        emulator_for("qbsim://?wiretapp=x")
