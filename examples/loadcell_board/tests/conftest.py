"""What the load-cell board's tests share: a virtual clock (time moves only when somebody
sleeps on it, as in a dry run) and a pty whose other end the test plays the board on."""

from __future__ import annotations

import os
import time
import tty
from collections.abc import Iterator

import pytest

from orchestrator.api import ForceSensor


class VirtualClock:
    """An ``orchestrator.api.Clock`` whose time only moves on ``sleep_until``."""

    is_virtual = True

    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def now(self) -> float:
        return self.t

    def sleep_until(self, deadline: float) -> None:
        self.t = max(self.t, deadline)


class PtyBoard:
    """The board's end of a pty: the test writes the bytes a board would send."""

    def __init__(self) -> None:
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.path = os.ttyname(slave)
        os.close(slave)

    def send(self, data: bytes) -> None:
        os.write(self.master, data)

    def received(self) -> bytes:
        os.set_blocking(self.master, False)
        try:
            return os.read(self.master, 4096)
        except (BlockingIOError, OSError):
            return b""

    def unplug(self) -> None:
        if self.master >= 0:
            os.close(self.master)
            self.master = -1


def wait_frames(sensor: ForceSensor, frames: int, timeout_s: float = 3.0) -> None:
    """Poll ``sensor`` on the wall clock until it has taken ``frames`` good frames."""
    deadline = time.monotonic() + timeout_s
    while sensor.stats.frames < frames and time.monotonic() < deadline:
        time.sleep(0.005)
        sensor.poll()


@pytest.fixture
def clock() -> VirtualClock:
    return VirtualClock()


@pytest.fixture
def pty_board() -> Iterator[PtyBoard]:
    board = PtyBoard()
    yield board
    board.unplug()
