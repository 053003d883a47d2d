"""The driver against a board the test plays byte for byte on a real pty: the banner, samples
stamped with the board's time, corrupt frames counted and never passed on, sequence gaps
counted, timeouts, a vanished port, a wrong rate, an unplugged amplifier, a board reset."""

from __future__ import annotations

import threading
import time

import pytest
from conftest import PtyBoard, wait_frames
from handshake_loadcell_board import codec
from handshake_loadcell_board.driver import LoadCellBoard
from handshake_loadcell_board.wall_clock import WallClock

from orchestrator.api import (
    BoardStats,
    DeviceError,
    DeviceLostError,
    DeviceTimeoutError,
    ForceSensor,
)

BANNER = codec.encode_banner("1.0.0", 80, 128)


def later(pty: PtyBoard, data: bytes, delay_s: float = 0.05) -> threading.Timer:
    """Send ``data`` as the board once the driver has opened the port (opening flushes)."""
    timer = threading.Timer(delay_s, pty.send, args=(data,))
    timer.start()
    return timer


def connected(pty: PtyBoard, first: bytes = BANNER, **kwargs: object) -> LoadCellBoard:
    board = LoadCellBoard(pty.path, clock=WallClock(), threaded=False, banner_timeout_s=1.0,
                          **kwargs)  # type: ignore[arg-type]
    later(pty, first)
    board.connect()
    return board


def test_it_is_a_force_sensor_and_streams_newtons_stamped_with_board_time(
        pty_board: PtyBoard) -> None:
    board = connected(pty_board)
    assert isinstance(board, ForceSensor) and board.banner == codec.Banner("1.0.0", 80, 128)
    assert board.latest() is None and board.heartbeat_age() == float("inf")
    pty_board.send(b"".join(codec.encode_sample(i, 5_000 + 12_500 * i, 1000 + i)
                            for i in range(4)))
    wait_frames(board, 4)
    sample = board.latest()
    assert sample is not None
    assert (sample.raw, sample.seq, sample.board_time_us) == ((1003,), 3, 5_000 + 3 * 12_500)
    assert sample.sample_time is not None and sample.sample_time <= sample.host_time
    assert board.stats == BoardStats(4, 0, 0) and board.rate_hz == 80.0
    assert board.heartbeat_age() < 1.0
    board.close()


def test_corrupt_frames_are_counted_never_passed_on_and_gaps_count_as_dropped(
        pty_board: PtyBoard) -> None:
    board = connected(pty_board)
    good = codec.encode_sample(0, 0, 100)
    bad = bytearray(codec.encode_sample(1, 12_500, 99_999))
    bad[10] ^= 0x40  # the force field, the checksum now fails
    gap = codec.encode_sample(5, 62_500, 200)  # 1..4 never came
    pty_board.send(good + bytes(bad) + b"\x00\xff" + gap)
    wait_frames(board, 2)
    sample = board.latest()
    assert sample is not None and sample.raw == (200,)
    assert board.stats.frames == 2 and board.stats.dropped == 4 and board.stats.corrupt >= 1
    board.close()


def test_a_silent_port_is_a_timeout_that_names_the_sketch(pty_board: PtyBoard) -> None:
    board = LoadCellBoard(pty_board.path, clock=WallClock(), banner_timeout_s=0.2,
                          reply_timeout_s=0.1)
    start = time.monotonic()
    with pytest.raises(DeviceTimeoutError, match="loadcell_board sketch"):
        board.connect()
    assert time.monotonic() - start < 1.0
    assert pty_board.received() == codec.COMMAND_BANNER  # it asked for the banner once


def test_a_board_that_did_not_reset_answers_the_banner_request(pty_board: PtyBoard) -> None:
    def answer() -> None:
        deadline = time.monotonic() + 2
        while time.monotonic() < deadline:
            if codec.COMMAND_BANNER in pty_board.received():
                pty_board.send(BANNER)
                return
            time.sleep(0.01)

    threading.Thread(target=answer, daemon=True).start()
    board = LoadCellBoard(pty_board.path, clock=WallClock(), banner_timeout_s=0.1)
    board.connect()
    assert board.banner is not None
    board.close()


def test_a_vanished_port_is_the_lost_error_on_the_next_poll(pty_board: PtyBoard) -> None:
    board = connected(pty_board)
    pty_board.unplug()
    time.sleep(0.05)
    with pytest.raises(DeviceLostError, match="USB cable"):
        for _ in range(50):
            board.poll()
            time.sleep(0.01)
    with pytest.raises(DeviceLostError):
        board.latest()
    board.close()


def test_connect_after_a_lost_port_opens_it_again(pty_board: PtyBoard) -> None:
    board = connected(pty_board)
    with pytest.raises(DeviceError, match="already connected"):
        board.connect()
    again = PtyBoard()
    try:
        board.port = again.path  # the board came back on another node, as a re-plug may do
        pty_board.unplug()
        with pytest.raises(DeviceLostError):
            for _ in range(50):
                board.poll()
                time.sleep(0.01)
        later(again, BANNER)
        board.connect()
        assert board.banner is not None and board.latest() is None
        board.close()
    finally:
        again.unplug()


def test_a_board_at_another_rate_than_the_rigs_is_refused_naming_the_rate_pin(
        pty_board: PtyBoard) -> None:
    with pytest.raises(DeviceError, match="RATE pin"):
        connected(pty_board, codec.encode_banner("1.0.0", 10, 128), rate_hz=80)


def test_an_unplugged_amplifier_is_a_device_error_naming_the_wiring(
        pty_board: PtyBoard) -> None:
    board = connected(pty_board)
    pty_board.send(codec.encode_fault(codec.ERROR_NO_AMPLIFIER))
    with pytest.raises(DeviceError, match="HX711 stopped answering"):
        for _ in range(100):
            board.poll()
            time.sleep(0.01)
    board.close()


def test_a_board_reset_restarts_its_numbers_without_counting_drops(
        pty_board: PtyBoard) -> None:
    board = connected(pty_board)
    pty_board.send(codec.encode_sample(40, 500_000, 10) + codec.encode_sample(41, 512_500, 10))
    wait_frames(board, 2)
    pty_board.send(BANNER + codec.encode_sample(0, 12_500, 20))
    wait_frames(board, 3)
    assert board.board_resets == 1 and board.stats.dropped == 0
    sample = board.latest()
    assert sample is not None and (sample.seq, sample.board_time_us) == (0, 12_500)
    board.close()


def test_board_time_carries_on_across_the_micros_wrap(pty_board: PtyBoard) -> None:
    board = connected(pty_board)
    top = 2**32 - 6_000
    pty_board.send(codec.encode_sample(0, top, 0) + codec.encode_sample(1, 6_500, 0))
    wait_frames(board, 2)
    sample = board.latest()
    assert sample is not None and sample.board_time_us == 2**32 + 6_500
    board.close()
