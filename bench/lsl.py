"""LSL costs the control loop nothing it can feel: loop lateness p99 and the ``x`` -> open
latency, with and without the LSL outlets, side by side in one run.

    python bench/lsl.py                 # about 3 min
    python bench/lsl.py --seconds 1 --runs 8 --presses 10
    python bench/lsl.py --rt 50         # the loop on SCHED_FIFO, as a --rt run has it

Real-clock runs of the production Orchestrator (emulated devices, simulated participant, a
step trial of ``--seconds``), alternately without and with the LSL outlets (all three open, a
real pylsl inlet in another process pulling every stream); in each, ``x`` is pressed during
the trial's second hold and timed to the open frame on the hand's wire. Each run gives its
tick lateness p99 and one press. Target: with/without within 1.1x for the lateness (median of
the runs' p99, printed with the interquartile range of the runs' p99 and the load average)
and the x latency (p99 of the presses). The outlets are in the LSL publisher process, as in a
run (orchestrator/lab/lsl_publisher.py).

Also printed, not a target: a stress figure for ``x`` from short virtual-clock runs (as in
bench/emergency.py), where the loop runs flat out and the publisher has 100 times the samples
per second a real run gives it. LSL traffic stays on this machine (an LSL config with
ResolveScope = machine is written for the inlet and this process).
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

# docs/lab-integration.md's loopback file, quiet
LSL_CONFIG = ("[ports]\nIPv6 = disable\nPortRange = 64\n[multicast]\nResolveScope = machine\n"
              "[lab]\nKnownPeers = {127.0.0.1}\n[tuning]\nMulticastMinRTT = 0.05\n"
              "[log]\nlevel = -2\n")
TARGET_RATIO = 1.1
CONSUMER = """
import sys, time, pylsl
prefix = sys.argv[1]
inlets = {}
while True:
    for info in pylsl.resolve_streams(0.2):
        if info.name().startswith(prefix) and info.uid() not in inlets:
            inlets[info.uid()] = pylsl.StreamInlet(info, max_buflen=60, processing_flags=0)
    for uid, inlet in list(inlets.items()):
        try:
            inlet.pull_chunk(timeout=0.0)
        except pylsl.LostError:
            del inlets[uid]
"""


def _protocol(tmp: Path, hold_s: float) -> Path:
    path = tmp / f"bench_lsl_{hold_s:g}.yaml"
    path.write_text(f"name: bench_lsl\nphases:\n  - {{kind: step, levels: [8000, 15000], "
                    f"hold_s: {hold_s:g}, repeats: 1, rest_s: 0.2}}\n")
    return path


def one_run(tmp: Path, k: int, *, lsl: bool, realtime: bool, press: bool,
            rng: random.Random, pylsl) -> tuple[float, float | None, float]:
    """One run: (lateness p99, x -> open latency or None, wall time per tick), seconds."""
    from hardware.fsr.driver import FsrBoard
    from hardware.qb import codec
    from hardware.qb.driver import SoftHand
    from hardware.sim import faults, registry
    from hardware.sim.world import SimWorld
    from orchestrator.control.clock import MonotonicClock, VirtualClock
    from orchestrator.lab.lsl import LabStreams
    from orchestrator.operator.inputs import OperatorInput
    from orchestrator.run.launch import execute, prepare_new, unique_rig_name
    from orchestrator.simulation import population
    from orchestrator.simulation.operator import SimulatedOperator
    from orchestrator.simulation.participant import SimulatedParticipant

    open_frame = codec.set_inputs(0, 0, 1)
    clock = MonotonicClock() if realtime else VirtualClock()
    participant = f"B{k:05d}"
    prepared = prepare_new(_protocol(tmp, HOLD_S[realtime]), participant, tmp / "s", clock,
                           mode="dry-run")
    person = SimulatedParticipant(population.draw(participant, 0))
    world = SimWorld(clock, person, channels=3)
    name = unique_rig_name()
    world.register(name)
    plan = faults.FaultPlan(f"qbsim://{name}?id=1", clock)
    writes: list[tuple[float, int]] = []
    plan.on_write = lambda data, t: writes.append((t, threading.get_ident())) if (
        data == open_frame) else None
    hand = SoftHand(faults.register(f"{name}-hand", plan), clock=clock)
    board = FsrBoard(f"fsrsim://{name}?rate=100", clock=clock)
    inputs = OperatorInput()
    holding = threading.Event()
    seen: dict[str, object] = {}
    press_at = 1.5 * HOLD_S[realtime] if realtime else 0.4  # real clock: in the second hold

    class Agent(SimulatedOperator):
        def on_tick(self, orch, rec) -> None:
            seen["orch"] = orch
            if orch.handler is not None and rec.inputs.t - orch.handler.t_start > press_at:
                holding.set()
            super().on_tick(orch, rec)

    def presser() -> None:
        if not holding.wait(30.0):
            return
        time.sleep(rng.uniform(0.0, 0.005))
        seen["ident"] = threading.get_ident()
        seen["t"] = time.perf_counter()
        inputs.emergency("operator pressed x", "operator")

    streams = None
    around = None
    if RT_PRIORITY is not None:  # as --rt PRIO runs it: the loop on SCHED_FIFO
        from orchestrator.control.realtime import RealtimeSettings
        from orchestrator.run.realtime_request import RealtimePlan, wrap_around

        rt_plan: object = RealtimePlan(RealtimeSettings(priority=RT_PRIORITY))
    else:
        rt_plan = None
    if lsl:
        streams = LabStreams(pylsl, prepared.session, prepared.protocol, clock,
                             prefix=PREFIX, mode="dry-run")
        streams.open()
        streams.start_markers()
        around = streams.attach
    thread = threading.Thread(target=presser, daemon=True)
    if press:
        thread.start()
    t_start = time.perf_counter()
    try:
        if rt_plan is not None:
            around = wrap_around(rt_plan, around)  # type: ignore[arg-type]
        execute(prepared, clock=clock, hand=hand, board=board, sessions_root=tmp / "s",
                inputs=inputs, agent=Agent(person), around=around)
        seen["wall"] = time.perf_counter() - t_start  # the run only, not opening or closing
    finally:
        if press:
            thread.join(5.0)
        if streams is not None:
            streams.close()
        registry.unregister(name)
        faults.unregister(f"{name}-hand")
        prepared.session.close()
    p99 = seen["orch"].loop.stats.percentile(99)
    latency = None
    if "t" in seen:
        own = [t for t, who in writes if who == seen["ident"] and t >= seen["t"]]
        latency = own[0] - seen["t"] if own else None
    return p99, latency, float(seen["wall"]) / max(1, seen["orch"].loop.stats.ticks)


HOLD_S = {True: 1.0, False: 1.5}
RT_PRIORITY: int | None = None


def _p99(values: list[float]) -> float:
    return float(np.percentile(values, 99))


def _iqr(values: list[float]) -> str:
    q1, q3 = np.percentile(values, [25, 75])
    return f"{q1 * 1e3:.3f}-{q3 * 1e3:.3f} ms"


def _load(avg: tuple[float, float, float]) -> str:
    return " ".join(f"{x:.1f}" for x in avg)
PREFIX = f"bench{os.getpid()}"


def main() -> int:
    global HOLD_S, RT_PRIORITY
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.0,
                    help="length of each real-clock run's trial (default 1)")
    ap.add_argument("--runs", type=int, default=30, help="real-clock runs per side (default 30)")
    ap.add_argument("--presses", type=int, default=20,
                    help="virtual-clock x presses per side (default 20)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rt", type=int, default=None, metavar="PRIO",
                    help="run the loop as --rt PRIO runs it (SCHED_FIFO), both sides")
    args = ap.parse_args()
    RT_PRIORITY = args.rt
    HOLD_S = {True: args.seconds / 2, False: 1.5}
    from hardware import urls

    urls.register()  # the emulated ports (qbsim://, fsrsim://, fault://)
    with tempfile.TemporaryDirectory(prefix="bench-lsl-") as tmp_s:
        tmp = Path(tmp_s)
        cfg = tmp / "lsl_api.cfg"
        cfg.write_text(LSL_CONFIG)
        os.environ["LSLAPICFG"] = str(cfg)
        from orchestrator.lab.lsl import LslMissing, load_pylsl

        try:
            pylsl = load_pylsl()
        except LslMissing as exc:
            print(exc, file=sys.stderr)
            return 2
        consumer = subprocess.Popen([sys.executable, "-c", CONSUMER, PREFIX],
                                    env=dict(os.environ), stderr=subprocess.DEVNULL)
        rng = random.Random(args.seed)
        late: dict[bool, list[float]] = {False: [], True: []}
        lat: dict[bool, list[float]] = {False: [], True: []}
        stress: dict[bool, list[float]] = {False: [], True: []}
        work: dict[bool, list[float]] = {False: [], True: []}
        k = 0
        load_before = os.getloadavg()
        try:
            for _ in range(args.runs):  # alternate, so a load change hits both sides alike
                for side in (False, True):
                    k += 1
                    p99, got, _ = one_run(tmp, k, lsl=side, realtime=True, press=True, rng=rng,
                                       pylsl=pylsl)
                    late[side].append(p99)
                    if got is not None:
                        lat[side].append(got)
            for _ in range(args.presses):
                for side in (False, True):
                    k += 1
                    _, got, per_tick = one_run(tmp, k, lsl=side, realtime=False, press=True,
                                               rng=rng, pylsl=pylsl)
                    work[side].append(per_tick)
                    if got is not None:
                        stress[side].append(got)
        finally:
            consumer.kill()
            consumer.wait()
    ok = True
    load_after = os.getloadavg()
    print(f"LSL side by side: {args.runs} real-clock runs per side ({args.seconds:g} s trial, x "
          f"pressed in its second hold) and {args.presses} virtual-clock x presses per side; "
          + (f"the loop on SCHED_FIFO {args.rt} (--rt)" if args.rt else "normal priority"))
    print(f"  load average (1, 5, 15 min): before {_load(load_before)}, after "
          f"{_load(load_after)} on {os.cpu_count()} cores")
    rows = (("loop lateness p99", late, np.median, "median of the runs' p99", True),
            ("x -> open", lat, _p99, "p99 of the real-clock presses", True),
            ("x -> open, median", lat, np.median, "median of the real-clock presses", False),
            ("x -> open, stress", stress, _p99, "virtual clock, loop flat out: not the target",
             False),
            ("wall time per tick", work, np.median, "virtual clock, flat out: not the target",
             False))
    for label, data, stat, per, target in rows:
        if not data[False] or not data[True]:
            print(f"  {label:<18} (no data)")
            ok &= not target
            continue
        without, with_ = stat(data[False]), stat(data[True])
        ratio = with_ / without if without > 0 else float("inf")
        if target:
            ok &= ratio <= TARGET_RATIO
        print(f"  {label:<18} without {without * 1e3:7.3f} ms   with --lsl {with_ * 1e3:7.3f} ms"
              f"   ratio {ratio:5.2f}x  ({per})")
        if stat is np.median:
            print(f"  {'':<18} IQR     {_iqr(data[False])}   with --lsl {_iqr(data[True])}")
    pairs = [b / a for a, b in zip(late[False], late[True], strict=False) if a > 0]
    if pairs:
        q1, q2, q3 = np.percentile(pairs, [25, 50, 75])
        print(f"  lateness p99 ratio of each run with --lsl to the run before it without: "
              f"median {q2:.2f}x, IQR {q1:.2f}-{q3:.2f}x ({len(pairs)} pairs)")
    print(f"  target: both ratios <= {TARGET_RATIO}x")
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
