"""Benchmark the SoftHand driver's per-tick cost, beside bare transports measured in the same run.

    python bench/qb_driver.py            # 20 000 in-process ticks, 3 000 pty ticks (~5 s)
    python bench/qb_driver.py --ticks 100000

One tick = ``read_state()`` (GET_CURR_AND_MEAS, 6 bytes out, 16 back) + ``set_reference()``
(SET_INPUTS, 10 bytes out), what the control loop does every period.

- in process: the driver on ``qbsim://`` with a virtual clock advancing 1 ms a tick, against
  pyserial's own ``loop://`` moving the same 32 bytes (write + read back). Also printed: how
  many times faster than real time a 1 kHz dry run could go on this part alone.
- pty: the driver against ``handshake emulate qb-hand`` in another process, against a bare
  pty round trip (a subprocess answering 16 bytes per request, no decoding) with the same
  pyserial calls.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

import serial

from hardware import urls
from hardware.base import DEVICE_Q_MAX
from hardware.qb import codec
from hardware.qb.driver import SoftHand
from hardware.sim import registry
from hardware.sim.motor import MotorPlant
from orchestrator.control.clock import MonotonicClock, VirtualClock

ECHO = r"""
import os, sys, tty
m, s = os.openpty(); tty.setraw(s)
print(os.ttyname(s), flush=True)
reply = b"\x3a" * 16
while True:
    data = os.read(m, 64)
    for _ in range(data.count(b"\x86\x86")):  # one reply per GET_CURR_AND_MEAS request
        os.write(m, reply)
"""


def per_tick(fn, ticks: int) -> list[float]:
    """Seconds per call of ``fn(k)``, one sample per tick."""
    out = []
    pc = time.perf_counter
    for k in range(ticks):
        t0 = pc()
        fn(k)
        out.append(pc() - t0)
    return out


def summary(name: str, samples: list[float]) -> float:
    s = sorted(samples)
    p50, p99 = s[len(s) // 2], s[int(len(s) * 0.99)]
    print(
        f"  {name:<34} p50 {p50 * 1e6:7.1f} us   p99 {p99 * 1e6:7.1f} us"
        f"   max {s[-1] * 1e6:8.1f} us"
    )
    return statistics.median(samples)


def in_process(ticks: int) -> None:
    clock = VirtualClock()
    registry.register("bench", registry.SimRig(clock, hand=MotorPlant()))
    hand = SoftHand("qbsim://bench", clock=clock)
    hand.connect()
    hand.activate()

    def tick(k: int) -> None:
        clock.advance(0.001)
        hand.read_state()
        hand.set_reference((k * 7) % DEVICE_Q_MAX)

    loop = serial.serial_for_url("loop://", timeout=0)
    req, rep, ref = codec.get_curr_and_meas(1), b"\x3a" * 16, codec.set_inputs(100, 0, 1)

    def bare(k: int) -> None:
        loop.write(req)  # the emulator's side of the exchange, on a plain loopback
        loop.read(6)
        loop.write(rep)
        loop.read(16)
        loop.write(ref)
        loop.read(10)

    print(f"in process, {ticks} ticks:")
    d = summary("driver on qbsim:// (virtual clock)", per_tick(tick, ticks))
    b = summary("pyserial loop:// same bytes", per_tick(bare, ticks))
    print(f"  ratio driver / loop:// = {d / b:.2f}")
    print(
        f"  this part alone lets a dry run go {0.01 / d:.0f}x real time at 100 Hz"
        f" (target > 500x), {0.001 / d:.0f}x at 1 kHz"
    )


def over_pty(ticks: int) -> None:
    emu = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "emulate", "qb-hand"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    echo = subprocess.Popen(
        [sys.executable, "-c", ECHO], stdout=subprocess.PIPE, text=True
    )
    try:
        hand = SoftHand(emu.stdout.readline().strip(), clock=MonotonicClock())
        hand.connect()
        hand.activate()
        port = serial.Serial(echo.stdout.readline().strip(), 2_000_000, timeout=0.05)
        req = codec.get_curr_and_meas(1)
        ref = codec.set_inputs(100, 0, 1)

        def bare(k: int) -> None:
            port.write(req)
            if len(port.read(16)) != 16:
                raise RuntimeError("echo server did not answer")
            port.write(ref)

        def tick(k: int) -> None:
            hand.read_state()
            hand.set_reference((k * 7) % DEVICE_Q_MAX)

        print(f"pty, {ticks} ticks:")
        d = summary("driver vs emulate qb-hand", per_tick(tick, ticks))
        b = summary("bare pty round trip (echo)", per_tick(bare, ticks))
        print(f"  ratio driver / bare pty = {d / b:.2f}")
    finally:
        emu.terminate()
        echo.kill()
        emu.wait()
        echo.wait()


def main() -> None:
    urls.register()  # the emulated ports below (qbsim://, fsrsim://, fault://)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=20000, help="in-process ticks")
    ap.add_argument("--pty-ticks", type=int, default=3000, help="pty ticks")
    args = ap.parse_args()
    in_process(args.ticks)
    over_pty(args.pty_ticks)


if __name__ == "__main__":
    main()
