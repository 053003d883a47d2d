"""How much the FSR driver costs: per tick in a dry run, and per frame on a pseudo-terminal.

    python bench/fsr_driver.py [--ticks 50000] [--frames 2000]

1. Dry run (CPU time per tick): one 100 Hz loop tick = advance the virtual clock 10 ms,
   ``poll()``, ``latest()`` through ``fsrsim://`` (emulator encodes, driver decodes and
   checks). Baseline in the same run: the bare codec work for one frame (encode + incremental
   decode). The speed-up over real time is 10 ms / tick cost; the target is > 500x.
2. Pty delivery: another process writes frames to a raw pty as a board would; the threaded driver's
   ``host_time`` minus the write time, p50/p99/max. Baseline in the same run: the same board
   process read by a bare select() + read() loop (the OS's own wake-up cost).
"""

from __future__ import annotations

import argparse
import os
import select
import statistics
import subprocess
import sys
import time
import timeit
import tty
from pathlib import Path

from hardware import urls
from hardware.fsr import codec
from hardware.fsr.driver import FsrBoard
from hardware.fsr.emulator import ConstantCounts
from hardware.sim import registry
from orchestrator.control.clock import MonotonicClock, VirtualClock


def dry_run_tick_us(ticks: int) -> tuple[float, float]:
    """(driver tick cost, bare codec cost) in microseconds."""
    clock = VirtualClock()
    registry.register("bench", registry.SimRig(clock, sensors=ConstantCounts((100, 400, 900))))
    board = FsrBoard("fsrsim://bench", clock=clock)
    board.connect()

    def tick() -> None:
        clock.advance(0.01)
        board.poll()
        board.latest()

    # CPU time, not wall time: other processes on a shared machine must not inflate the figure
    tick_s = timeit.timeit(tick, number=ticks, timer=time.process_time) / ticks
    board.close()
    decoder, seq = codec.FrameDecoder(), iter(range(10**9))

    def bare() -> None:
        decoder.feed(codec.encode_data(next(seq), 123_456_789, (100, 400, 900)))

    bare_s = timeit.timeit(bare, number=ticks, timer=time.process_time) / ticks
    return tick_s * 1e6, bare_s * 1e6


def percentiles(values: list[float]) -> tuple[float, float, float]:
    q = statistics.quantiles(values, n=100)
    return q[49], q[98], max(values)


BOARD_SCRIPT = r"""
import os, sys, time
from hardware.fsr import codec
fd, frames = int(sys.argv[1]), int(sys.argv[2])
time.sleep(0.1)  # pyserial flushes input on open: speak once the port is open
os.write(fd, codec.encode_banner("1.0.0", 100, 3))
for _ in range(2):
    line = b""
    while not line.endswith(b"\n"):
        line += os.read(fd, 1)
    os.write(fd, codec.encode_reply(chr(line[0]), int(line[1:])))
time.sleep(0.05)
for i in range(frames):
    time.sleep(0.002)
    # board time = the writer's CLOCK_MONOTONIC in us, so the host can subtract it
    os.write(fd, codec.encode_data(i, int(time.perf_counter() * 1e6) % codec.U32, (1, 2, 3)))
"""


def _start_board(frames: int):
    master, slave = os.openpty()
    tty.setraw(slave)
    root = str(Path(__file__).resolve().parent.parent)
    player = subprocess.Popen(
        [sys.executable, "-c", BOARD_SCRIPT, str(master), str(frames)], pass_fds=(master,),
        cwd=root,
    )
    return master, slave, player


def _latency_s(arrived_s: float, board_time_us: int) -> float:
    return ((round(arrived_s * 1e6) - board_time_us) % codec.U32) / 1e6


def pty_latencies(frames: int) -> tuple[list[float], list[float]]:
    """(driver delivery latencies, bare pty delivery latencies) in seconds. The board is another
    process, as the real one is, so it does not share the driver's GIL. Both sides read
    perf_counter (CLOCK_MONOTONIC); MonotonicClock only subtracts its own t0."""
    clock = MonotonicClock()
    master, slave, player = _start_board(frames)
    driver = FsrBoard(os.ttyname(slave), clock=clock, threaded=True)
    driver.connect()
    got: list[float] = []
    last = None
    while len(got) < frames:
        sample = driver.wait_for_sample(last, timeout_s=1.0)
        if sample is None:
            break
        got += [_latency_s(clock._t0 + s.host_time, s.board_time_us) for s in driver.drain()]
        last = sample.seq
    player.wait()
    driver.close()
    os.close(master)
    os.close(slave)

    # Baseline: the same board process, read by a bare select() + os.read() loop.
    master, slave, player = _start_board(frames)
    bare: list[float] = []
    buf = b""
    while len(bare) < frames:
        if not select.select([slave], [], [], 1.0)[0]:
            break
        buf += os.read(slave, 4096)
        arrived = clock._t0 + clock.now()
        *lines, buf = buf.split(b"\n")
        for line in lines:
            if line.startswith(b"$B"):
                os.write(slave, b"R100\nS1\n")
            elif line.startswith(b"$D"):
                bare.append(_latency_s(arrived, int(line.split(b",")[2])))
    player.wait()
    os.close(master)
    os.close(slave)
    return got, bare


def main() -> int:
    urls.register()  # the emulated ports below (qbsim://, fsrsim://, fault://)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=50_000)
    parser.add_argument("--frames", type=int, default=2000)
    args = parser.parse_args()

    tick_us, bare_us = dry_run_tick_us(args.ticks)
    print(f"dry-run tick (advance + poll + latest): {tick_us:.2f} us "
          f"= {10_000 / tick_us:.0f}x real time at 100 Hz")
    print(f"  baseline bare codec encode+decode:     {bare_us:.2f} us "
          f"(driver tick / baseline = {tick_us / bare_us:.2f}x)")

    got, bare = pty_latencies(args.frames)
    p50, p99, top = (v * 1e6 for v in percentiles(got))
    b50, b99, btop = (v * 1e6 for v in percentiles(bare))
    print(f"pty frame -> driver sample ({len(got)} frames): "
          f"p50 {p50:.0f} us, p99 {p99:.0f} us, max {top:.0f} us")
    print(f"  baseline bare select+read of the pty:      "
          f"p50 {b50:.0f} us, p99 {b99:.0f} us, max {btop:.0f} us "
          f"(p99 ratio {p99 / b99:.1f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
