"""LSL costs the control loop nothing it can feel: loop lateness p99 and the ``x`` -> open
latency, with and without the LSL outlets, side by side in one run.

    python bench/lsl.py                 # about 40 s
    python bench/lsl.py --seconds 2 --presses 20

Lateness: real-clock runs of the production Orchestrator (emulated devices, simulated
participant, a step trial of ``--seconds``), alternately without and with ``--lsl`` (the three
outlets open, a real pylsl inlet in another process pulling every stream). ``x``: short
virtual-clock runs, as in bench/emergency.py -- the loop thread runs flat out, so the LSL
publisher has the most samples per second to push it will ever have -- with ``x`` pressed
during the holds, timed to the open frame on the hand's wire. Target: with/without within
1.1x for both p99s. LSL traffic stays on this machine (an LSL config with ResolveScope =
machine is written for the inlet and this process).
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

LSL_CONFIG = "[ports]\nIPv6 = disable\n[multicast]\nResolveScope = machine\n" \
             "KnownPeers = {127.0.0.1}\n[log]\nlevel = -2\n"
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
            rng: random.Random, pylsl) -> tuple[float, float | None]:
    """One run; returns (lateness p99 in s, x -> open latency in s or None)."""
    from hardware.fsr.driver import FsrBoard
    from hardware.qb import codec
    from hardware.qb.driver import SoftHand
    from hardware.sim import faults, registry
    from hardware.sim.participant import ParticipantProfile, SimulatedParticipant
    from hardware.sim.world import SimWorld
    from orchestrator.control.clock import MonotonicClock, VirtualClock
    from orchestrator.lab.lsl import LabStreams
    from orchestrator.launch import execute, prepare_new, unique_rig_name
    from orchestrator.operator.inputs import OperatorInput
    from orchestrator.simrig import participant_seed
    from orchestrator.simulated_operator import SimulatedOperator

    open_frame = codec.set_inputs(0, 0, 1)
    clock = MonotonicClock() if realtime else VirtualClock()
    participant = f"B{k:05d}"
    prepared = prepare_new(_protocol(tmp, HOLD_S[realtime]), participant, tmp / "s", clock,
                           mode="dry-run")
    person = SimulatedParticipant(ParticipantProfile.draw(participant,
                                                          participant_seed(participant, 0)))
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

    class Agent(SimulatedOperator):
        def on_tick(self, orch, rec) -> None:
            seen["orch"] = orch
            if orch.handler is not None and rec.inputs.t - orch.handler.t_start > 0.4:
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
    if lsl:
        streams = LabStreams(pylsl, prepared.session, prepared.protocol, clock,
                             prefix=PREFIX, mode="dry-run")
        streams.open()
        streams.start_markers()
        around = streams.attach
    thread = threading.Thread(target=presser, daemon=True)
    if press:
        thread.start()
    try:
        execute(prepared, clock=clock, hand=hand, board=board, sessions_root=tmp / "s",
                inputs=inputs, agent=Agent(person), around=around)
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
    return p99, latency


HOLD_S = {True: 1.0, False: 1.5}
PREFIX = f"bench{os.getpid()}"


def main() -> int:
    global HOLD_S
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0,
                    help="length of each real-clock run's trial (default 2)")
    ap.add_argument("--runs", type=int, default=6, help="real-clock runs per side (default 6)")
    ap.add_argument("--presses", type=int, default=40, help="x presses per side (default 40)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    HOLD_S = {True: args.seconds / 2, False: 1.5}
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
        k = 0
        try:
            for _ in range(args.runs):  # alternate, so a load change hits both sides alike
                for side in (False, True):
                    k += 1
                    late[side].append(one_run(tmp, k, lsl=side, realtime=True, press=False,
                                              rng=rng, pylsl=pylsl)[0])
            for _ in range(args.presses):
                for side in (False, True):
                    k += 1
                    got = one_run(tmp, k, lsl=side, realtime=False, press=True, rng=rng,
                                  pylsl=pylsl)[1]
                    if got is not None:
                        lat[side].append(got)
        finally:
            consumer.kill()
            consumer.wait()
    ok = True
    print(f"LSL side by side ({args.runs} real-clock runs of {args.seconds:g} s and "
          f"{args.presses} x presses per side)")
    for label, data, per in (("loop lateness p99", late, "median of the runs' p99"),
                             ("x -> open p99", lat, "over all presses")):
        if label.startswith("loop"):
            without, with_ = np.median(data[False]), np.median(data[True])
        else:
            without, with_ = np.percentile(data[False], 99), np.percentile(data[True], 99)
        ratio = with_ / without if without > 0 else float("inf")
        ok &= ratio <= TARGET_RATIO
        print(f"  {label:<18} without {without * 1e3:7.3f} ms   with --lsl "
              f"{with_ * 1e3:7.3f} ms   ratio {ratio:5.2f}x  ({per}; target <= "
              f"{TARGET_RATIO}x)")
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
