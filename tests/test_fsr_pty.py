"""The same driver on pseudo-terminals: `handshake emulate fsr-board`, and a hand-driven board
whose bytes the test writes itself (to put corrupt frames on the wire)."""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import threading
import tty

import pytest

from hardware.base import DeviceLostError
from hardware.fsr import codec
from hardware.fsr.driver import FsrBoard
from orchestrator.control.clock import MonotonicClock
from tests.conftest import read_line_matching, stop_process


@pytest.fixture
def emulated_board():
    """`handshake emulate fsr-board` in a subprocess; yields (process, device path)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "emulate", "fsr-board", "--counts", "10,500,1023"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        yield proc, read_line_matching(proc.stdout, r"/dev/pts/\d+", 10.0)
    finally:
        stop_process(proc)


@pytest.mark.parametrize("threaded", [True, False])
def test_driver_streams_from_the_pty_emulator_at_the_set_rate(emulated_board, threaded):
    _, path = emulated_board
    clock = MonotonicClock()
    board = FsrBoard(path, clock=clock, rate_hz=50, threaded=threaded)
    board.connect()
    assert board.banner is not None  # the emulator resets when the port opens, like an Uno
    start = clock.now()
    while clock.now() - start < 0.4:
        board.poll()
        clock.sleep_until(clock.now() + 0.005)
    samples = board.drain()
    board.close()
    assert 12 <= len(samples) <= 22  # 20 expected; fewer only if the machine starves the emulator
    assert all(s.raw == (10, 500, 1023) for s in samples)
    assert {b.board_time_us - a.board_time_us for a, b in itertools.pairwise(samples)} == {20_000}
    assert board.stats.dropped == 0 and board.stats.corrupt == 0


@pytest.mark.parametrize("threaded", [True, False])
def test_killing_the_emulator_mid_stream_raises_device_lost_quickly(emulated_board, threaded):
    proc, path = emulated_board
    clock = MonotonicClock()
    board = FsrBoard(path, clock=clock, threaded=threaded)
    board.connect()
    board.wait_for_sample(None, timeout_s=1.0)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed = clock.now()
    with pytest.raises(DeviceLostError, match=path):
        while clock.now() - killed < 2.0:
            board.poll()
            board.latest()
            clock.sleep_until(clock.now() + 0.005)
    assert clock.now() - killed < 0.5
    board.close()  # never hangs on a dead port


def test_the_emulator_prints_the_path_first_and_stops_on_sigterm(emulated_board):
    proc, path = emulated_board
    assert os.path.exists(path)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=2.0) == 0


class HandPlayedBoard:
    """The test plays the board on a raw pty: it expects given command lines and answers each
    as the firmware does. Not a stand-in for our code: it is the other end of the wire."""

    def __init__(self, banner: bool, expected: list[bytes]) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.path = os.ttyname(self.slave)
        self.received: list[bytes] = []
        self._banner, self._expected = banner, expected
        self._thread = threading.Thread(target=self._play, daemon=True)
        self._thread.start()

    def _play(self) -> None:
        clock = MonotonicClock()
        clock.sleep_until(0.1)  # pyserial flushes input on open: speak once the port is open
        if self._banner:
            os.write(self.master, codec.encode_banner("1.0.0", 100, 3))
        for _ in self._expected:
            got = b""
            while not got.endswith(b"\n"):
                got += os.read(self.master, 1)
            self.received.append(got)
            letter, value = chr(got[0]), got[1:-1]
            reply = (letter, 0, 0) if letter == "P" else (letter, int(value))
            os.write(self.master, codec.encode_reply(*reply))

    def write(self, data: bytes) -> None:
        os.write(self.master, data)

    def close(self) -> None:
        self._thread.join(timeout=1.0)
        os.close(self.master)
        os.close(self.slave)


def test_a_board_that_did_not_reset_is_found_by_a_ping():
    expected = [b"S0\n", b"P\n", b"C3\n", b"R100\n", b"K500\n", b"S1\n"]
    wire = HandPlayedBoard(banner=False, expected=expected)
    board = FsrBoard(wire.path, clock=MonotonicClock(), threaded=False, banner_timeout_s=0.3)
    board.connect()
    board.close()
    wire.close()
    assert board.banner is None
    assert wire.received == expected


def test_corrupt_frames_on_the_wire_are_counted_and_never_passed_on():
    wire = HandPlayedBoard(banner=True, expected=[b"R100\n", b"K500\n", b"S1\n"])
    clock = MonotonicClock()
    board = FsrBoard(wire.path, clock=clock, threaded=False, banner_timeout_s=1.0)
    board.connect()
    good = [codec.encode_data(i, i * 10_000, (i, 2 * i, 3 * i)) for i in range(6)]
    bad = bytearray(good[2])
    bad[10] ^= 0x04  # one bit flipped in a reading: its checksum no longer matches
    wire.write(good[0] + good[1] + bytes(bad) + good[3][:9] + b"\xff\x00garbage\n")
    wire.write(good[4] + good[5])
    clock.sleep_until(clock.now() + 0.05)
    board.poll()
    seqs = [s.seq for s in board.drain()]
    stats = board.stats
    board.close()
    wire.close()
    assert seqs == [0, 1, 4, 5]
    assert stats.corrupt == 2 and stats.dropped == 2 and stats.frames == 4
