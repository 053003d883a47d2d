"""How close the clock fit puts each sample to the time it was really taken.

    python bench/clock.py [--seeds 10] [--seconds 30] [--figure clock.png] [--pty RUNS]

An emulated board (``fsrsim://``, through the real driver, on a virtual clock, so the truth is
known to the nanosecond) whose clock runs 200 ppm fast and whose frames arrive up to 3 ms late
at random. Per seed, after the first 10 s: how far each corrected sample time (``t_sample``) is
from the truth, against the baseline of the same run, the arrival time (``host_time``) the
samples had before the fit; and how far the fitted drift is from 200 ppm. Last, the fit's CPU
cost per frame against the codec's decoding of the same frame. ``--figure`` draws one seed:
the arrival delays, the fitted line and the corrected times' error. ``--pty RUNS`` then runs
the real path RUNS times: ``handshake emulate fsr-board`` in a process of its own on the wall
clock (it prints its boot time, the truth), read through its pty by the real driver; per run
the machine's load, the drift error after 10 s, and how far the next 2 s of corrected times
are from the truth (their median, the path's fixed latency, and their p99 and max around it,
against the baseline: the arrival times' spread around their own median); then how many runs
met both 10 ppm and 0.2 ms. Each run is followed by one whose driver asks for no time
beacons, the baseline of the drift error. ``bench/clock_split.py`` shows where the pty
path's delay goes.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
import timeit
from pathlib import Path
from typing import Any

from hardware import urls
from hardware.clock_fit import ClockSync
from hardware.fsr import codec
from hardware.fsr.driver import FsrBoard
from hardware.fsr.emulator import ConstantCounts
from hardware.sim import registry
from orchestrator.control.clock import MonotonicClock, VirtualClock

DRIFT_PPM = 200.0
USB_DELAY_MS = 3.0
SETTLE_S = 10.0


def one_board(seed: int, seconds: float) -> dict[str, Any]:
    """Run one emulated board; the errors (s) of arrival and corrected times after SETTLE_S."""
    clock = VirtualClock(2.0)
    registry.register("bench-clock", registry.SimRig(clock, sensors=ConstantCounts((1, 2, 3))))
    try:
        board = FsrBoard(f"fsrsim://bench-clock?drift_ppm={DRIFT_PPM:g}"
                         f"&usb_delay_ms={USB_DELAY_MS:g}&seed={seed}", clock=clock,
                         history=int(seconds * 100) + 200)
        board.connect()
        emulator = board._serial.board  # type: ignore[attr-defined]
        start = clock.now()
        drift_at_settle = None
        while clock.now() < start + seconds:
            clock.sleep_until(emulator.next_frame_time())
            board.poll()
            if drift_at_settle is None and clock.now() >= start + SETTLE_S:
                fit = board.clock_fit
                drift_at_settle = fit.drift_ppm if fit is not None else float("nan")
        samples = board.drain()
        fit = board.clock_fit
        board.close()
    finally:
        registry.unregister("bench-clock")
    truth = [emulator.host_time_of(s.board_time_us) for s in samples]
    return {"start": start, "samples": samples, "truth": truth, "fit": fit,
            "drift_at_settle": drift_at_settle,
            "raw": [s.host_time - t for s, t in zip(samples, truth, strict=True)
                    if t >= start + SETTLE_S],
            "corrected": [s.t_sample - t for s, t in zip(samples, truth, strict=True)
                          if t >= start + SETTLE_S]}


def one_pty_board(seed: int, beacon_hz: int | None) -> dict[str, float]:
    """The emulator in its own process through a pty: the drift error (ppm) after SETTLE_S
    and, over the next 2 s, the corrected times - truth (their median, the path's fixed
    latency, and the p99 and max around it, in ms) against the baseline, the arrival times'
    spread around their own median. ``beacon_hz`` None: the driver's default."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "emulate", "fsr-board", "--drift-ppm",
         f"{DRIFT_PPM:g}", "--usb-delay-ms", f"{USB_DELAY_MS:g}", "--seed", str(seed)],
        stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        path = proc.stdout.readline().strip()  # the first line: the pty's path
        clock = MonotonicClock()
        board = FsrBoard(path, clock=clock, history=4096, beacon_hz=beacon_hz)
        board.connect()
        boot_line = proc.stdout.readline().split()  # "boot SECONDS" once the port opened
        boot = float(boot_line[1]) - clock._t0  # both on CLOCK_MONOTONIC
        start = clock.now()
        clock.sleep_until(start + SETTLE_S)
        fit = board.clock_fit
        board.drain()
        clock.sleep_until(start + SETTLE_S + 2.0)
        samples = board.drain()
        board.close()
    finally:
        proc.terminate()
        proc.wait(timeout=5)
    truth = [boot + s.board_time_us * 1e-6 / (1 + DRIFT_PPM * 1e-6) for s in samples]
    errors = [s.t_sample - t for s, t in zip(samples, truth, strict=True)]
    arrivals = [s.host_time - t for s, t in zip(samples, truth, strict=True)]
    latency = statistics.median(errors)
    around = sorted(abs(e - latency) * 1e3 for e in errors)
    raw_median = statistics.median(arrivals)
    return {"drift": fit.drift_ppm - DRIFT_PPM if fit is not None else float("nan"),
            "latency": latency * 1e3, "p99": around[min(len(around) - 1, int(0.99 * len(around)))],
            "max": around[-1], "raw_max": max(abs(a - raw_median) for a in arrivals) * 1e3}


def pty_runs(runs: int) -> bool:
    """Print RUNS runs of the real path with the driver's beacons, each followed by one
    without (the baseline: the samples alone, as from firmware before beacons); whether
    every run with beacons met 10 ppm and 0.2 ms."""
    print(f"\nover a pty, in its own process, on the wall clock ({runs} runs of 12 s with the "
          "driver's beacons, each followed by one without)")
    print(f"{'run':>4}{'load 1 min':>12}{'drift error':>14}{'latency':>10}{'p99':>9}{'max':>9}"
          f"{'baseline':>10}{'no beacons':>14}")
    results, bare, loads = [], [], []
    for k in range(1, runs + 1):
        loads.append(os.getloadavg()[0])
        r = one_pty_board(k, None)
        results.append(r)
        bare.append(one_pty_board(k, 0))
        print(f"{k:4d}{loads[-1]:12.2f}{r['drift']:+11.2f} ppm{r['latency']:7.3f} ms"
              f"{r['p99']:6.3f} ms{r['max']:6.3f} ms{r['raw_max']:7.3f} ms"
              f"{bare[-1]['drift']:+10.2f} ppm", flush=True)
    drifts = sorted(abs(r["drift"]) for r in results)
    bare_drifts = sorted(abs(r["drift"]) for r in bare)
    passed = sum(abs(r["drift"]) < 10.0 and r["max"] < 0.2 for r in results)
    p99 = sorted(r["p99"] for r in results)
    print(f"passed {passed}/{runs} (drift < 10 ppm and every corrected time within 0.2 ms of "
          f"truth + the fixed latency); load {min(loads):.2f}..{max(loads):.2f}, "
          f"{os.cpu_count()} cores")
    print(f"drift error: median {statistics.median(drifts):.2f} ppm, worst {drifts[-1]:.2f} ppm; "
          f"corrected time around the latency: p99 median {statistics.median(p99):.3f} ms, "
          f"worst {p99[-1]:.3f} ms, worst max {max(r['max'] for r in results):.3f} ms")
    print(f"baseline without beacons: drift error median {statistics.median(bare_drifts):.2f} "
          f"ppm, worst {bare_drifts[-1]:.2f} ppm, {sum(d >= 10.0 for d in bare_drifts)}/{runs} "
          f"over 10 ppm; ratio with / without beacons: median "
          f"{statistics.median(drifts) / statistics.median(bare_drifts):.2f}, worst "
          f"{drifts[-1] / bare_drifts[-1]:.2f}")
    ratio = statistics.median(r["max"] / r["raw_max"] for r in results)
    print(f"ratio corrected / baseline (arrival) spread, max per run: median {ratio:.3f}")
    return passed == runs


def spread(errors: list[float]) -> tuple[float, float, float]:
    """p50, p99 and max of |error| in ms."""
    a = sorted(abs(e) * 1e3 for e in errors)
    return a[len(a) // 2], a[min(len(a) - 1, int(0.99 * len(a)))], a[-1]


def fit_cost_us(frames: int = 20000) -> tuple[float, float]:
    """(ClockSync.add per frame, codec decode per frame) in CPU microseconds."""
    sync, k = ClockSync(), iter(range(10**9))

    def add() -> None:
        i = next(k)
        sync.add(i * 0.01, 3.0 + i * 0.01 + (i * 7919 % 3000) * 1e-6)

    line = codec.encode_data(1, 123_456_789, (100, 400, 900))
    add_s = timeit.timeit(add, number=frames, timer=time.process_time) / frames
    dec_s = timeit.timeit(lambda: codec.decode_line(line), number=frames,
                          timer=time.process_time) / frames
    return add_s * 1e6, dec_s * 1e6


def draw(run: dict[str, Any], path: Path) -> None:
    """The arrival delays of one run, the fitted line, and the corrected times' error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = [x - run["start"] for x in run["truth"]]
    arrival = [(s.host_time - x) * 1e3 for s, x in zip(run["samples"], run["truth"], strict=True)]
    fixed = [(s.t_sample - x) * 1e3 for s, x in zip(run["samples"], run["truth"], strict=True)]
    fig, ax = plt.subplots(figsize=(8, 3.6))
    ax.plot(t, arrival, ".", ms=2, color="0.6", label="arrival - truth (host_time)")
    ax.plot(t, fixed, "-", lw=1.2, color="C3", label="corrected - truth (t_sample)")
    ax.axvline(SETTLE_S, color="0.3", ls=":", lw=1)
    ax.set_xlabel("host time since the board's reset (s)")
    ax.set_ylabel("ms after the sample was taken")
    fit = run["fit"]
    ax.set_title(f"board {DRIFT_PPM:g} ppm fast, USB delay up to {USB_DELAY_MS:g} ms: fitted "
                 f"{fit.drift_ppm:.1f} ppm, jitter {fit.jitter_ms:.2f} ms", fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"figure: {path}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="boards to run (default 10)")
    parser.add_argument("--seconds", type=float, default=30.0,
                        help="length of each run, > 10 s (default 30)")
    parser.add_argument("--figure", type=Path, default=None, help="draw the first run here")
    parser.add_argument("--pty", type=int, default=0, metavar="RUNS",
                        help="also run the emulator in its own process over a pty RUNS times")
    args = parser.parse_args()
    if args.seconds <= SETTLE_S + 1:
        parser.error(f"--seconds must be over {SETTLE_S + 1:g}")
    urls.register()
    runs = [one_board(seed, args.seconds) for seed in range(1, args.seeds + 1)]
    raw = [e for r in runs for e in r["raw"]]
    corrected = [e for r in runs for e in r["corrected"]]
    drifts = [abs(r["drift_at_settle"] - DRIFT_PPM) for r in runs]
    r50, r99, rmax = spread(raw)
    c50, c99, cmax = spread(corrected)
    print(f"{args.seeds} boards, {DRIFT_PPM:g} ppm fast, USB delay up to {USB_DELAY_MS:g} ms, "
          f"judged after {SETTLE_S:g} s ({len(corrected)} samples)")
    print(f"{'':34}{'p50':>10}{'p99':>10}{'max':>10}")
    print(f"{'baseline: arrival time - truth':34}{r50:9.3f} {r99:9.3f} {rmax:9.3f}  ms")
    print(f"{'corrected sample time - truth':34}{c50:9.3f} {c99:9.3f} {cmax:9.3f}  ms")
    print(f"ratio corrected / baseline (max): {cmax / rmax:.3f}  (target: max < 0.2 ms)")
    print(f"drift error at {SETTLE_S:g} s: median {statistics.median(drifts):.2f} ppm, "
          f"max {max(drifts):.2f} ppm (target < 10 ppm)")
    add_us, dec_us = fit_cost_us()
    print(f"fit per frame {add_us:.2f} us CPU, against decoding the frame {dec_us:.2f} us: "
          f"{add_us / dec_us:.2f}x")
    frames_s = sum(r["fit"].frames for r in runs) / (args.seeds * args.seconds)
    print(f"frames a second with the driver's beacons: {frames_s:.0f} (100 samples), so the fit "
          f"takes {frames_s * add_us / 1e3:.2f} ms of CPU a second")
    if args.figure is not None:
        draw(runs[0], args.figure)
    pty_ok = pty_runs(args.pty) if args.pty > 0 else True
    return 0 if cmax < 0.2 and max(drifts) < 10.0 and pty_ok else 1


if __name__ == "__main__":
    sys.exit(main())
