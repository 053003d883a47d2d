"""Benchmark the control loop against a naive sleep loop and cyclictest, in one run.

    python bench/loop.py              # 10 s at 100 Hz and at 1000 Hz (about 50 s in all)
    python bench/loop.py --seconds 2  # shorter
    python bench/loop.py --load 2 --rt 80 --seconds 5   # 2 CPU hogs: without and with --rt

Every loop does the same realistic per-tick work: FSR chain + delay line + safety envelope +
C4 controller through the force map + one CSV row to a temp file (small in-bench fakes stand
in for the hand and the board, so only our code is timed). Printed per rate: tick lateness
p50/p99/max, missed deadlines, drift; the naive ``time.sleep(period)`` loop doing the same
work; cyclictest (rt-tests) at 1 kHz when installed; per-tick work median; and the ratios.

``--guardian`` measures what the guardian (orchestrator.control.guardian_link) costs the loop:
1 kHz runs without and with a live guardian process, alternated (``--pairs`` of each, so a
change in the machine's load hits both), pooled. Target: p99 lateness with it <= 1.1x without.

``--load N`` starts N CPU-hog processes for the measurement (stopped afterwards) and prints, at
1 kHz, side by side: the ControlLoop at normal priority, the ControlLoop as ``--rt PRIO`` runs
it (SCHED_FIFO loop thread, garbage collection only in its idle slack:
``orchestrator.run.realtime_request``), and cyclictest at the same load without and with
``-p PRIO``.
Targets with ``--rt``: missed deadlines < 0.5 %, p99 lateness <= 2x cyclictest's at PRIO.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from _load import add_load_argument, cpu_load

from hardware.base import HandLimits, HandState, SensorSample
from hardware.qb import codec
from orchestrator.control import realtime as rt
from orchestrator.control.clock import MonotonicClock
from orchestrator.control.controllers import PRESETS
from orchestrator.control.delay import DelayLine
from orchestrator.control.force_map import ForceMap
from orchestrator.control.gc_pause import TickCollector
from orchestrator.control.loop import ControlLoop, TickRecord
from orchestrator.control.modes import ControllerMode, TickInputs
from orchestrator.control.safety import SafetyEnvelope, SafetyLimits
from orchestrator.control.sensor_chain import SensorChain
from orchestrator.recording.session import CLOCK_COLUMNS, TRIAL_COLUMNS, TrialWriter


class BenchHand:
    device, port = "SoftHand", "bench://hand"

    def __init__(self, clock):
        self.clock, self.q = clock, 0

    def set_reference(self, q_ref):
        self.q = q_ref

    def read_state(self):
        return HandState(self.q, 120, self.clock.now())

    def open(self):
        self.q = 0

    @property
    def limits(self):
        return HandLimits()


class BenchBoard:
    """A fresh frame every poll, a squeeze that varies so contact and F_h change."""

    device, port = "FSR board", "bench://fsr"

    def __init__(self, clock):
        self.clock, self.seq, self._latest = clock, 0, None

    def poll(self):
        t = self.clock.now()
        a = int(300 + 250 * math.sin(2 * math.pi * 0.5 * t))
        self.seq += 1
        self._latest = SensorSample((a, a // 2, 20), self.seq, int(t * 1e6), t)

    def latest(self):
        return self._latest

    @property
    def rate_hz(self):
        return 1000.0

    def heartbeat_age(self):
        return self.clock.now() - self._latest.host_time


def build(clock, rate, tmpdir: Path, name: str):
    """A ControlLoop with the real chain/delay/envelope/C4 mode and a CSV row per tick."""
    hand, board = BenchHand(clock), BenchBoard(clock)
    fm = ForceMap()
    env = SafetyEnvelope(SafetyLimits(), hand.limits)
    env.set_participant(9000, fm)
    writer = TrialWriter(tmpdir / f"{name}.csv", [*TRIAL_COLUMNS, *CLOCK_COLUMNS], clock=clock)

    def on_tick(rec: TickRecord) -> None:
        writer.write(rec, phase="bench", trial=1, controller="C4")

    loop = ControlLoop(
        clock=clock,
        rate_hz=rate,
        hand=hand,
        board=board,
        chain=SensorChain(),
        delay=DelayLine(0.12),
        envelope=env,
        mode=ControllerMode(PRESETS["C4"], fm, q0=9000),
        on_tick=on_tick,
    )
    return loop, writer


def pct(a, p):
    return float(np.percentile(a, p)) if len(a) else math.nan


def run_control_loop(rate, seconds, tmpdir):
    clock = MonotonicClock()
    loop, writer = build(clock, rate, tmpdir, f"loop-{rate:g}")
    loop.run(max_ticks=int(rate * seconds))
    writer.close()
    late = np.frombuffer(loop.stats.lateness_s, dtype=np.float64)
    return {
        "p50": pct(late, 50),
        "p99": pct(late, 99),
        "max": float(late.max()),
        "missed": loop.stats.missed,
        "deadlines": loop.stats.ticks + loop.stats.missed,
        "drift": loop.stats.drift_s,
    }


def run_guarded_loop(rate, seconds, tmpdir, guarded, trips, k=0):
    """The ControlLoop alone, or with a live guardian process stamped every tick (its hand
    port is /dev/null: the bench hand has none)."""
    from orchestrator.control.guardian_link import GuardianLink

    clock = MonotonicClock()
    loop, writer = build(clock, rate, tmpdir, f"guard-{guarded}-{rate:g}-{k}")
    link, fd = None, None
    if guarded:
        fd = os.open(os.devnull, os.O_WRONLY)
        link = GuardianLink.start(hand_fd=fd, open_first=codec.open_burst(1),
                                  open_repeat=codec.set_inputs(0, 0, 1), session_dir=tmpdir,
                                  timeout_s=0.15, clock=clock, port=os.devnull,
                                  on_trouble=lambda why, _event: trips.append(why))
        link.arm(loop, link.on_trouble)
    try:
        loop.run(max_ticks=int(rate * seconds))
    finally:
        writer.close()
        if link is not None:
            link.disarm(loop)
            link.close()
            os.close(fd)
    return np.frombuffer(loop.stats.lateness_s, dtype=np.float64).copy()


def guardian_overhead(seconds, pairs) -> bool:
    """Loop lateness without and with the guardian, alternated in one run."""
    trips: list[str] = []
    plain, guarded = [], []
    with tempfile.TemporaryDirectory() as d:
        for k in range(pairs):
            plain.append(run_guarded_loop(1000.0, seconds, Path(d), False, trips, k))
            guarded.append(run_guarded_loop(1000.0, seconds, Path(d), True, trips, k))
    a, b = np.concatenate(plain), np.concatenate(guarded)
    ratio = pct(b, 99) / max(pct(a, 99), 1e-9)
    beat_ns = _beat_cost_ns()
    load = os.getloadavg()
    print(f"\nthe guardian's cost: 1 kHz, {pairs} x {seconds:g} s without and with it, "
          f"alternated (load average {load[0]:.1f} on {os.cpu_count()} CPUs)")
    print(f"{'':22}{'p50 late':>12}{'p99 late':>12}{'max late':>12}")
    for name, r in (("without the guardian", a), ("with the guardian", b)):
        print(f"{name:22}{us(pct(r, 50)):>12}{us(pct(r, 99)):>12}{us(float(r.max())):>12}")
    ok = ratio <= 1.1 and not trips
    print(f"p99 with / without = {ratio:.2f} (target <= 1.1: {'ok' if ratio <= 1.1 else 'MISSED'})"
          f"; guardian trips: {len(trips)}; one heartbeat stamp (beat()) costs the loop "
          f"{beat_ns:.0f} ns (median of 200k)")
    return ok


def _beat_cost_ns(n=200_000):
    from types import SimpleNamespace

    from orchestrator.control.guardian_link import GuardianLink

    fd = os.open(os.devnull, os.O_WRONLY)
    with tempfile.TemporaryDirectory() as d:
        link = GuardianLink.start(hand_fd=fd, open_first=codec.open_burst(1),
                                  open_repeat=codec.set_inputs(0, 0, 1), session_dir=Path(d),
                                  timeout_s=1.0, clock=MonotonicClock(), port=os.devnull,
                                  on_trouble=lambda why, _event: None)
        try:
            link.arm(SimpleNamespace(beat=None), link.on_trouble)
            beat, pc = link.beat, time.perf_counter_ns
            samples = np.empty(n)
            for i in range(n):
                t0 = pc()
                beat()
                samples[i] = pc() - t0
        finally:
            link.close()
            os.close(fd)
    return float(np.median(samples))


def run_rt_loop(rate, seconds, tmpdir, prio):
    """The ControlLoop as ``--rt PRIO`` runs it, on a thread of its own: SCHED_FIFO, setup
    frozen and garbage collected only in the loop's idle slack
    (orchestrator.run.realtime_request)."""
    out: dict = {}

    def body() -> None:
        try:
            rt.set_fifo(0, prio)
        except OSError as exc:
            out["error"] = f"SCHED_FIFO {prio} refused ({exc.strerror})"
            return
        clock = MonotonicClock()
        loop, writer = build(clock, rate, tmpdir, f"rt-{rate:g}")
        gc_ = TickCollector(clock, loop.period_s)
        gc_.start()
        loop.idle = gc_.idle
        try:
            loop.run(max_ticks=int(rate * seconds))
        finally:
            gc_.stop()
            writer.close()
        late = np.frombuffer(loop.stats.lateness_s, dtype=np.float64)
        out.update(p50=pct(late, 50), p99=pct(late, 99), max=float(late.max()),
                   missed=loop.stats.missed, deadlines=loop.stats.ticks + loop.stats.missed,
                   drift=loop.stats.drift_s, gc=gc_.count, gc_max=gc_.max_s)

    t = threading.Thread(target=body, name="rt-loop")
    t.start()
    t.join()
    return out


def under_load(n, seconds, prio) -> bool:
    """Side by side at 1 kHz with ``n`` CPU hogs: without and with --rt, and cyclictest."""
    print(f"\n1 kHz for {seconds:g} s each, with {n} CPU hogs on {os.cpu_count()} CPUs "
          f"(load {' '.join(f'{x:.2f}' for x in os.getloadavg())} before)")
    with tempfile.TemporaryDirectory() as d, cpu_load(n):
        tmp = Path(d)
        rows = [("ControlLoop", run_control_loop(1000.0, seconds, tmp)),
                (f"ControlLoop --rt {prio}", run_rt_loop(1000.0, seconds, tmp, prio))]
        ct_plain = run_cyclictest(seconds)
        ct_rt = run_cyclictest(seconds, prio)
    print(f"{'':26}{'missed':>18}{'p50 late':>12}{'p99 late':>12}{'max late':>12}")
    for name, r in rows:
        if "error" in r:
            print(f"{name:26}{r['error']}")
            continue
        miss = f"{r['missed']} ({100 * r['missed'] / r['deadlines']:.2f}%)"
        gc_ = f"   gc {r['gc']}x, max {r['gc_max'] * 1e6:.0f} us, between ticks" if (
            "gc" in r) else ""
        print(f"{name:26}{miss:>18}{us(r['p50']):>12}{us(r['p99']):>12}{us(r['max']):>12}{gc_}")
    for name, ct in (("cyclictest", ct_plain), (f"cyclictest -p {prio}", ct_rt)):
        if ct is None or "error" in ct:
            print(f"{name:26}{'not installed' if ct is None else ct['error']}")
            continue
        miss = f"({ct['missed_pct']:.2f}%)"
        print(f"{name:26}{miss:>18}{us(ct['p50']):>12}{us(ct['p99']):>12}{us(ct['max']):>12}")
    plain, rtr = rows[0][1], rows[1][1]
    if "error" in rtr:
        return False
    miss_pct = 100 * rtr["missed"] / rtr["deadlines"]
    ok = miss_pct < 0.5
    print(f"\nwith --rt {prio}: missed {miss_pct:.3f}% (target < 0.5%: "
          f"{'ok' if ok else 'MISSED'}); without: "
          f"{100 * plain['missed'] / plain['deadlines']:.3f}%")
    if not (ct_rt and "p99" in ct_rt and ct_rt["p99"] > 0):
        # the p99 target is a ratio to cyclictest at the same load: without it, no verdict
        print("cannot judge p99 <= 2x cyclictest: cyclictest "
              f"{'is not installed (apt install rt-tests)' if ct_rt is None else 'failed'}")
        ok = False
    else:
        ratio = rtr["p99"] / ct_rt["p99"]
        plain_ratio = plain["p99"] / ct_plain["p99"] if ct_plain and ct_plain.get("p99") else (
            math.nan)
        ok &= ratio <= 2.0
        print(f"ControlLoop --rt p99 / cyclictest -p {prio} p99 = {ratio:.2f} (target <= 2: "
              f"{'ok' if ratio <= 2 else 'MISSED'}); without --rt / cyclictest: "
              f"{plain_ratio:.2f}")
    print(f"p99 lateness without / with --rt: {plain['p99'] / max(rtr['p99'], 1e-9):.1f}x")
    return ok


def run_naive_loop(rate, seconds, tmpdir):
    """Same work, then ``time.sleep(period)``: the loop people write first."""
    clock = MonotonicClock()
    loop, writer = build(clock, rate, tmpdir, f"naive-{rate:g}")
    period = 1.0 / rate
    n = int(rate * seconds)
    starts = np.empty(n)
    t0 = clock.now()
    seq = None
    for k in range(n):
        now = clock.now()
        starts[k] = now
        seq, _ = loop._tick(now, 0.0, seq)  # the identical per-tick work
        time.sleep(period)
    writer.close()
    ideal = t0 + np.arange(n) * period
    late = starts - ideal  # against the grid it was meant to follow: grows without bound
    jitter = np.diff(starts) - period
    end = starts[-1]
    deadlines = math.floor((end - t0) * rate) + 1
    return {
        "p50": pct(late, 50),
        "p99": pct(late, 99),
        "max": float(late.max()),
        "missed": deadlines - n,
        "deadlines": deadlines,
        "drift": float(late[-1]),
        "jitter_p99": pct(np.abs(jitter), 99),
    }


_HIST = re.compile(r"^(\d{6})\s+(\d+)\s*$")
_MAX = re.compile(r"# Max Latencies:\s+(\d+)")


def run_cyclictest(seconds, prio=0):
    """cyclictest -q -t1 -i1000 -l N [-m] -h: p50/p99/max wakeup latency (s) at 1 kHz."""
    exe = shutil.which("cyclictest")
    if exe is None:
        return None
    loops = int(seconds * 1000)
    base = [exe, "-q", "-t1", "-i1000", "-l", str(loops), "-h", "20000"]
    if prio:
        base += ["-p", str(prio)]
    for args in (base + ["-m"], base):  # -m (mlockall) needs privileges
        proc = subprocess.run(args, capture_output=True, text=True, timeout=seconds * 3 + 30)
        if proc.returncode == 0:
            break
    else:
        return {"error": proc.stderr.strip()[:200]}
    values, counts = [], []
    for line in proc.stdout.splitlines():
        m = _HIST.match(line)
        if m:
            values.append(int(m.group(1)))
            counts.append(int(m.group(2)))
    mx = _MAX.search(proc.stdout)
    max_us = int(mx.group(1)) if mx else max(values)
    counts = np.array(counts)
    values = np.array(values, dtype=float)
    total = counts.sum()
    overflow = loops - total
    if overflow > 0:  # beyond the histogram: count them at the max
        values = np.append(values, max_us)
        counts = np.append(counts, overflow)
        total = counts.sum()
    cum = np.cumsum(counts) / total

    def q(p):
        return float(values[np.searchsorted(cum, p / 100.0)]) * 1e-6

    # a wakeup L us late would have made a 1 kHz loop skip floor(L / 1000) deadlines
    skipped = int((np.floor(values / 1000.0) * counts).sum())
    return {"p50": q(50), "p99": q(99), "max": max_us * 1e-6, "mlock": "-m" in args,
            "missed_pct": 100.0 * skipped / (total + skipped)}


def per_tick_work(n=20000):
    """Median cost of (envelope + controller + CSV row) and of the whole tick, virtual time."""
    from orchestrator.control.clock import VirtualClock

    clock = VirtualClock()
    with tempfile.TemporaryDirectory() as d:
        loop, writer = build(clock, 1000.0, Path(d), "work")
        env, mode, board = loop.envelope, loop.mode, loop.board
        core = np.empty(n)
        whole = np.empty(n)
        seq = None
        pc = time.perf_counter_ns
        for k in range(n):
            clock.advance(0.001)
            t = clock.now()
            a = pc()
            seq, _ = loop._tick(t, 0.0, seq)
            whole[k] = pc() - a
            board.poll()
            inp = TickInputs(t, board.latest(), (1.0, 2.0, 0.1), 3.0, 2.5, True, 9500, 120)
            a = pc()
            env.check(inp, 0.0)
            cmd = mode.step(inp)
            with env.lock:
                q = env.command(cmd, t)
            writer.write(TickRecord(inp, q, cmd.F_r, None, 0.0), phase="b", trial=1,
                         controller="C4")
            core[k] = pc() - a
        writer.close()
    return float(np.median(core)) * 1e-9, float(np.median(whole)) * 1e-9


def us(x):
    return f"{x * 1e6:9.1f} us"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="per measurement (default 10)")
    ap.add_argument("--rates", default="100,1000", help="loop rates in Hz (default 100,1000)")
    ap.add_argument("--rt", type=int, default=0, metavar="PRIO",
                    help="run loops SCHED_FIFO at PRIO (and cyclictest -p PRIO); needs root")
    ap.add_argument("--guardian", action="store_true",
                    help="measure the guardian's cost to the loop (and nothing else)")
    ap.add_argument("--pairs", type=int, default=3, help="with --guardian: runs of each")
    add_load_argument(ap)
    args = ap.parse_args(argv)
    if args.guardian:
        with cpu_load(args.load):
            return 0 if guardian_overhead(args.seconds, args.pairs) else 1
    if args.load:
        return 0 if under_load(args.load, args.seconds, args.rt or 80) else 1
    rates = [float(r) for r in args.rates.split(",")]
    if args.rt:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt))
        except (PermissionError, OSError) as exc:
            print(f"--rt {args.rt}: {exc}; running SCHED_OTHER")
            args.rt = 0
    core, whole = per_tick_work()
    print(f"per-tick work median: envelope+controller+row {us(core)}, whole tick {us(whole)}"
          f"   (target < 50 us: {'ok' if core < 50e-6 else 'MISSED'})")
    ct = run_cyclictest(args.seconds, args.rt)
    ok = True
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for rate in rates:
            ours = run_control_loop(rate, args.seconds, tmp)
            naive = run_naive_loop(rate, args.seconds, tmp)
            print(f"\n{rate:g} Hz for {args.seconds:g} s")
            print(f"{'':14}{'p50 late':>12}{'p99 late':>12}{'max late':>12}"
                  f"{'missed':>16}{'drift':>14}")
            for name, r in (("ControlLoop", ours), ("naive sleep", naive)):
                miss = f"{r['missed']} ({100 * r['missed'] / r['deadlines']:.2f}%)"
                print(f"{name:14}{us(r['p50']):>12}{us(r['p99']):>12}{us(r['max']):>12}"
                      f"{miss:>16}{r['drift'] * 1e3:>11.3f} ms")
            print(f"naive loop drift / period: {naive['drift'] * rate:.1f} periods; "
                  f"its own period jitter p99 {us(naive['jitter_p99'])}")
            if rate == 1000.0:
                miss_pct = 100 * ours["missed"] / ours["deadlines"]
                ok &= miss_pct < 0.5
                print(f"missed at 1 kHz {miss_pct:.3f}% (target < 0.5%: "
                      f"{'ok' if miss_pct < 0.5 else 'MISSED'})")
                if ct and "p50" in ct:
                    ratio = ours["p99"] / ct["p99"] if ct["p99"] > 0 else math.inf
                    ok &= ratio <= 2.0
                    print(f"cyclictest 1 kHz{' (-m)' if ct['mlock'] else ''}: p50 {us(ct['p50'])}"
                          f" p99 {us(ct['p99'])} max {us(ct['max'])}; its stalls would miss "
                          f"{ct['missed_pct']:.2f}% of 1 kHz deadlines (the machine's own rate)")
                    print(f"ControlLoop missed / cyclictest-implied missed = "
                          f"{miss_pct / max(ct['missed_pct'], 1e-9):.2f}")
                    print(f"ControlLoop p99 / cyclictest p99 = {ratio:.2f} (target <= 2: "
                          f"{'ok' if ratio <= 2 else 'MISSED'})")
                else:
                    print(f"cyclictest: {'not installed' if ct is None else ct['error']}")
            ok &= abs(ours["drift"]) < 1.0 / rate
            print(f"drift ControlLoop {ours['drift'] * 1e6:.1f} us vs naive "
                  f"{naive['drift'] * 1e3:.1f} ms: ratio naive/ours "
                  f"{abs(naive['drift']) / max(abs(ours['drift']), 1e-9):.0f}x")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
