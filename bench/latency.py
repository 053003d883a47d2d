"""Sensor frame on the host -> the SET_INPUTS frame it causes, through the production code path.

    python bench/latency.py                   # 10 000 samples at 200 Hz (about 55 s)
    python bench/latency.py --rt 50           # the bench and both emulators SCHED_FIFO
    python bench/latency.py --samples 2000    # shorter
    python bench/latency.py --load 2 --rt 80  # with 2 CPU-hog processes running

Two emulators run as subprocesses on real pseudo-terminals (``handshake emulate fsr-board`` and
``handshake emulate qb-hand``); the real drivers (threaded ``FsrBoard``, ``SoftHand``) talk to
them through pyserial on a ``MonotonicClock``. The reaction path is event-driven: wait for the
board's next sample (``FsrBoard.wait_for_sample``, woken by the reader thread), then run the
production tick at once (``ControlLoop._tick``: poll, latest, sensor chain, delay line,
controller mode, safety envelope, hand.set_reference, then hand.read_state for the log and the
current check).

Measured with perf_counter_ns, per sample: from the driver's ``host_time`` of the sample (the
reader thread stamps it once the frame's bytes are read and checked) to ``set_reference``
returning (the SET_INPUTS bytes are in the hand's port), p50/p99/max, with a breakdown.
Beside it, interleaved sample by sample in the same run: the bare pty round trip (write a
byte, select + read it on the other side) and the ratio. Also printed: the frame's delivery
(board deadline -> host_time, above the fastest seen) and, for contrast, the sample age at
write in the fixed-rate ``ControlLoop.run`` the studies use. Target: p99 under 2 ms.

The board streams at most 200 Hz (the firmware's ceiling, which ``FsrBoard.set_rate`` enforces),
so ``--rate 500`` is measured at 200 Hz with a note; 10 000 samples then take about 52 s.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import os
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from _load import add_load_argument, cpu_load
from _pty import Emulator, PtyRoundTrip

from hardware.base import (
    DeviceError,
    DeviceTimeoutError,
    Hand,
    HandLimits,
    HandState,
)
from hardware.fsr import codec as fsr_codec
from hardware.fsr.driver import FsrBoard
from hardware.fsr.emulator import MAX_RATE_HZ
from hardware.qb.driver import SoftHand
from orchestrator.control.clock import MonotonicClock
from orchestrator.control.controllers import PRESETS
from orchestrator.control.delay import DelayLine
from orchestrator.control.force_map import ForceMap
from orchestrator.control.loop import ControlLoop, LoopResult, LoopStats, TickRecord
from orchestrator.control.modes import ControllerMode
from orchestrator.control.safety import SafetyEnvelope, SafetyLimits
from orchestrator.control.sensor_chain import SensorChain

TARGET_P99_S = 0.002
FAILED_NS = 1 << 62  # a tick whose device call timed out: later than anything measured
Q0 = 10000  # hand-size class 3


class TimedHand:
    """The real SoftHand, noting when the loop's two calls start and return
    (perf_counter_ns): four clock reads added to the production path, nothing else."""

    def __init__(self, hand: SoftHand) -> None:
        self.hand = hand
        self.device, self.port = hand.device, hand.port
        self.read_start = self.read_end = self.write_start = self.write_end = 0

    def read_state(self) -> HandState:
        """The hand's read_state, stamped."""
        self.read_start = time.perf_counter_ns()
        state = self.hand.read_state()
        self.read_end = time.perf_counter_ns()
        return state

    def set_reference(self, q_ref: int) -> None:
        """The hand's set_reference, stamped."""
        self.write_start = time.perf_counter_ns()
        self.hand.set_reference(q_ref)
        self.write_end = time.perf_counter_ns()

    def open(self) -> None:
        """Open the hand (the loop's way out)."""
        self.hand.open()

    @property
    def limits(self) -> HandLimits:
        """The limits the driver read from the device."""
        return self.hand.limits


@dataclass
class LastTick:
    """What on_tick saw last (the loop hands each record here)."""

    record: TickRecord | None = None

    def __call__(self, record: TickRecord) -> None:
        self.record = record


def clock_offset_ns(clock: MonotonicClock) -> int:
    """perf_counter_ns() - clock.now() in ns, from the tightest of 200 brackets (< 1 us off),
    so the driver's host_time can be compared with perf_counter_ns stamps."""
    best = None
    pc = time.perf_counter_ns
    for _ in range(200):
        a = pc()
        c = clock.now()
        b = pc()
        if best is None or b - a < best[0]:
            best = (b - a, (a + b) // 2 - round(c * 1e9))
    return best[1]


def build_loop(
    clock: MonotonicClock, hand: Hand, board: FsrBoard, controller: str,
    on_tick: Callable[[TickRecord], None],
) -> ControlLoop:
    """The production pieces, as the orchestrator wires them for a user-study trial."""
    fm = ForceMap()
    env = SafetyEnvelope(SafetyLimits(), hand.limits)
    env.set_participant(Q0, fm)
    return ControlLoop(
        clock=clock,
        rate_hz=board.rate_hz,
        hand=hand,
        board=board,
        chain=SensorChain(),
        delay=DelayLine(0.12),
        envelope=env,
        mode=ControllerMode(PRESETS[controller], fm, q0=Q0),
        on_tick=on_tick,
    )


def react(
    loop: ControlLoop, board: FsrBoard, timed: TimedHand, last: LastTick,
    clock: MonotonicClock, samples: int, warmup: int, rtt: PtyRoundTrip,
) -> dict[str, Any]:
    """Event-driven reaction to ``warmup + samples`` board samples; per sample the stamps (ns)
    and one interleaved bare pty round trip. Returns a dict of numpy arrays and counters."""
    off = clock_offset_ns(clock)
    cols = ("host", "go", "read_start", "read_end", "write_start", "write_end", "board", "rtt")
    out = {c: np.zeros(samples, dtype=np.int64) for c in cols}
    pc = time.perf_counter_ns
    wait_seq = loop_seq = None
    prev_seq = None
    unreacted = trips = 0
    failed: list[str] = []
    done, aborted = 0, None
    try:
        for i in range(warmup + samples):
            s = board.wait_for_sample(wait_seq, timeout_s=1.0)
            if s is None:
                raise RuntimeError("no sample from the board within 1 s")
            go = pc()
            try:
                loop_seq, trip = loop._tick(clock.now(), 0.0, loop_seq)
            except DeviceTimeoutError as exc:
                # the production loop would trip and end the trial here; the bench counts the
                # sample as never answered (infinitely late) and carries on with the next one
                wait_seq = s.seq
                if i >= warmup:
                    k = i - warmup
                    failed.append(exc.detail)
                    out["host"][k], out["write_end"][k] = 0, FAILED_NS
                    done = k + 1
                continue
            used = last.record.inputs.sample  # the sample this tick acted on (latest() inside)
            wait_seq = used.seq
            if prev_seq is not None and i >= warmup:
                unreacted += (used.seq - prev_seq - 1) % fsr_codec.U32
            prev_seq = used.seq
            if trip is not None:
                trips += 1
            rt = rtt.once_ns()  # right after the write: furthest from the next frame
            if i < warmup:
                continue
            k = i - warmup
            out["host"][k] = off + round(used.host_time * 1e9)
            out["go"][k] = go
            out["read_start"][k] = timed.read_start
            out["read_end"][k] = timed.read_end
            out["write_start"][k] = timed.write_start
            out["write_end"][k] = timed.write_end
            out["board"][k] = used.board_time_us * 1000
            out["rtt"][k] = rt
            done = k + 1
    except (DeviceError, RuntimeError) as exc:  # a device gone: report what was measured
        aborted = str(exc)
    for c in cols:
        out[c] = out[c][:done]
    out["unreacted"] = unreacted
    out["failed"] = failed
    out["trips"] = trips
    out["trip"] = loop.envelope.tripped
    out["aborted"] = aborted
    return out


def fixed_rate(
    clock: MonotonicClock, timed: TimedHand, board: FsrBoard, controller: str, seconds: float
) -> tuple[np.ndarray, LoopResult, LoopStats]:
    """The studies' fixed-rate ControlLoop.run for ``seconds``: sample age when its SET_INPUTS
    leaves (on_tick runs right after set_reference), in ns."""
    off = clock_offset_ns(clock)
    ages: list[int] = []

    def on_tick(rec: TickRecord) -> None:
        if rec.inputs.sample is not None:
            ages.append(timed.write_end - (off + round(rec.inputs.sample.host_time * 1e9)))

    loop = build_loop(clock, timed, board, controller, on_tick)
    res = loop.run(max_ticks=max(1, int(board.rate_hz * seconds)))
    return np.array(ages, dtype=np.int64), res, loop.stats


def stats_us(ns: np.ndarray) -> tuple[float, float, float]:
    """p50, p99 (unanswered samples count as infinitely late), max of the answered ones."""
    a = np.asarray(ns, dtype=np.float64)
    a = np.where(a >= FAILED_NS / 2, np.inf, a / 1e3)
    p50, p99 = np.percentile(a, [50, 99], method="higher")  # "higher": inf stays inf
    finite = a[np.isfinite(a)]
    return float(p50), float(p99), float(finite.max()) if len(finite) else np.inf


def row(name: str, ns: np.ndarray) -> tuple[float, float, float]:
    p50, p99, top = stats_us(ns)
    print(f"  {name:<44}{p50:9.1f} us{p99:10.1f} us{top:10.1f} us")
    return p50, p99, top


def set_fifo(pid: int, prio: int) -> bool:
    """SCHED_FIFO for ``pid`` (0: this thread and the threads it starts later)."""
    try:
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(prio))
    except (PermissionError, OSError) as exc:
        print(f"--rt {prio}: {exc}; running SCHED_OTHER")
        return False
    return True


def quietly(fn: Callable[[], object]) -> None:
    """Best-effort clean-up: a device already gone must not hide why we stopped."""
    try:
        fn()
    except Exception as exc:  # noqa: BLE001 - reported, and the emulators still get stopped
        print(f"clean-up: {fn.__qualname__}: {exc}", file=sys.stderr)


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} {five:.2f} {fifteen:.2f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10_000, help="samples measured (10000)")
    ap.add_argument("--rate", type=float, default=float(MAX_RATE_HZ),
                    help=f"board sample rate in Hz (default and maximum {MAX_RATE_HZ})")
    ap.add_argument("--controller", default="C4", choices=sorted(PRESETS))
    ap.add_argument("--counts", default="300,250,40",
                    help="constant FSR counts (default: contact, F_h about 15 N)")
    ap.add_argument("--loop-seconds", type=float, default=1.0,
                    help="fixed-rate ControlLoop.run for contrast (0 skips; default 1)")
    ap.add_argument("--rt", type=int, default=0, metavar="PRIO",
                    help="run the bench and both emulators SCHED_FIFO at PRIO (needs root)")
    add_load_argument(ap)
    args = ap.parse_args(argv)
    if args.samples < 1:
        ap.error("--samples must be >= 1")
    rate = round(args.rate)
    if rate > MAX_RATE_HZ:
        # the firmware's ceiling (115200 baud carries a 4-channel frame at 200 Hz); the
        # production driver refuses more, so that is the fastest real stream there is
        print(f"note: --rate {args.rate:g} is above the board's {MAX_RATE_HZ} Hz maximum "
              f"(firmware and FsrBoard.set_rate); measuring at {MAX_RATE_HZ} Hz")
        rate = MAX_RATE_HZ
    rate = max(1, rate)
    warmup = max(30, rate // 4)  # fills the 120 ms delay line, warms caches and the pty path

    # SIGTERM takes the same way out as Ctrl-C: the finally blocks stop every subprocess
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    if args.rt and not set_fifo(0, args.rt):  # before any thread starts: they inherit it
        args.rt = 0
    load_start = load()
    clock = MonotonicClock()
    rtt = PtyRoundTrip()
    try:
        with contextlib.ExitStack() as stack:
            stack.enter_context(cpu_load(args.load))  # SCHED_OTHER hogs, stopped on the way out
            fsr_emu = Emulator("fsr-board", "--rate", str(rate), "--counts", args.counts)
            hand_emu = Emulator("qb-hand")
            hand_path = stack.enter_context(hand_emu)
            fsr_path = stack.enter_context(fsr_emu)
            if args.rt:
                for emu in (hand_emu, fsr_emu):
                    set_fifo(emu.proc.pid, args.rt)
            hand = SoftHand(hand_path, clock=clock)
            stack.callback(quietly, hand.close)
            hand.connect()
            hand.activate()
            stack.callback(quietly, hand.deactivate)
            stack.callback(quietly, hand.open)
            board = FsrBoard(fsr_path, clock=clock, rate_hz=rate, threaded=True)
            stack.callback(quietly, board.close)
            board.connect()
            timed = TimedHand(hand)
            last = LastTick()
            loop = build_loop(clock, timed, board, args.controller, last)
            t_start = time.perf_counter()
            print(f"latency bench: {args.samples} samples at {board.rate_hz:g} Hz "
                  f"(about {(args.samples + warmup) / board.rate_hz + args.loop_seconds:.0f} s)"
                  f"; {os.cpu_count()} CPUs, load {load_start} (1/5/15 min)"
                  f"{f', {args.load} CPU hogs' if args.load else ''}"
                  f"{f', SCHED_FIFO {args.rt}' if args.rt else ''}", flush=True)
            r = react(loop, board, timed, last, clock, args.samples, warmup, rtt)
            hand_timeouts = hand.timeouts
            held = sent = None
            if r["aborted"] is None:
                held, sent = hand.read_inputs()[0], last.record.q_ref  # before the loop opens it
            ages = fixed = None
            if args.loop_seconds > 0 and r["aborted"] is None:
                ages, fixed, fixed_stats = fixed_rate(
                    clock, timed, board, args.controller, args.loop_seconds
                )
            elapsed = time.perf_counter() - t_start
            board_stats = board.stats
    except KeyboardInterrupt:
        print("\ninterrupted: emulators stopped", file=sys.stderr)
        return 130
    except (DeviceError, RuntimeError) as exc:
        print(f"bench stopped: {exc}", file=sys.stderr)
        return 2
    finally:
        rtt.close()

    answered = r["write_end"] != FAILED_NS
    total = r["write_end"] - r["host"]
    print(f"rig: fsr-board pty {fsr_path} at {board.rate_hz:g} Hz, counts {args.counts} -> "
          f"{args.controller} (q0 {Q0}) -> qb-hand pty {hand_path}"
          f"{f', SCHED_FIFO {args.rt}' if args.rt else ''}")
    print("path: FsrBoard reader thread -> wait_for_sample -> ControlLoop._tick "
          "(chain, delay, mode, envelope, set_reference; then read_state)")
    n = len(r["write_end"])
    if r["aborted"] is not None:
        print(f"RUN CUT SHORT after {n} of {args.samples} samples: {r['aborted']}")
    if n == 0:
        print("nothing measured: FAIL")
        return 1
    print(f"reacted to {n} samples after {warmup} warm-up ({elapsed:.1f} s); "
          f"{r['unreacted']} arrived while busy or in the same read (superseded); driver: "
          f"{board_stats.dropped} dropped, {board_stats.corrupt} corrupt; "
          f"envelope trips {r['trips']}{'' if r['trip'] is None else ': ' + r['trip'].reason}")
    print(f"hand: {hand_timeouts} request timeouts (retried), {len(r['failed'])} ticks failed "
          f"with DeviceTimeoutError (counted as never answered); last SET_INPUTS q_ref {sent}, "
          f"the hand emulator holds {held}{'' if held == sent else '  (MISMATCH)'}")
    for why, n in collections.Counter(r["failed"]).most_common(3):
        print(f"  {n} x {why[:110]}")
    print(f"\n  {'':<44}{'p50':>12}{'p99':>13}{'max':>13}")
    t50, t99, tmax = row("sample host_time -> SET_INPUTS written", total)
    row("  wake: host_time -> tick starts", (r["go"] - r["host"])[answered])
    row("  poll, latest, chain, delay, mode, envelope", (r["write_start"] - r["go"])[answered])
    row("  set_reference (SET_INPUTS write)", (r["write_end"] - r["write_start"])[answered])
    row("  then hand.read_state (after the write)", (r["read_end"] - r["read_start"])[answered])
    b50, b99, bmax = row("bare pty round trip (select+read), same run", r["rtt"][answered])
    print(f"  {'ratio latency / bare pty round trip':<44}{t50 / b50:9.1f} x {t99 / b99:9.1f} x "
          f"{tmax / bmax:9.1f} x")
    seen = (r["host"] - r["board"])[answered]
    row("delivery: board deadline -> host_time, - min", seen - seen.min())
    print("  (delivery is context, not in the latency: the fsr emulator paces its frames with "
          "poll() in whole ms, so up to 1 ms of it is the emulator's own lateness)")
    if ages is not None and len(ages):
        row("fixed-rate ControlLoop.run, sample age at write", ages)
        print(f"  ({fixed_stats.ticks} ticks at {board.rate_hz:g} Hz, {fixed_stats.missed} "
              f"missed, ended: {fixed.reason}; its age adds the phase between board and loop, "
              "up to one period)")
    ok = t99 < TARGET_P99_S * 1e6 and r["aborted"] is None
    print(f"\nmachine load: {load_start} at start, {load()} at end (1/5/15 min), "
          f"{os.cpu_count()} CPUs")
    print(f"p99 {t99 / 1e3:.3f} ms against the 2 ms target: {'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
