"""The emergency path, measured: ``x`` pressed at random moments in every kind of state, and
the time until the open command (SET_INPUTS 0) is on the hand's wire.

    python bench/emergency.py                  # 200 presses (about 25 s)
    python bench/emergency.py --presses 1000   # the full figure
    python bench/emergency.py --load 2 --rt 80 # 2 CPU hogs; loop SCHED_FIFO, presser above it

Each press is one short run of the production Orchestrator (simulated participant, emulated
devices, production drivers, simulated operator) on the virtual clock, so the loop thread runs
flat out and competes for the GIL as hard as it ever can. The hand's port is a ``fault://``
wrapper that stamps every write with ``time.perf_counter()``. When the run reaches the chosen
state a presser thread waits a random 0-5 ms and calls ``OperatorInput.emergency()`` - what the
key reader does on ``x`` - and the bench takes the first SET_INPUTS 0 written by that thread.

States: ready, holds (step trial), jogging (manual q0), handshakes (user study in contact),
questionnaire, suspended (sensor loss). Conditions, drawn at random per press:
``normal``; ``frozen-display`` (a live panel writing into a pipe nobody reads, so its thread
is stuck in write); ``blocked-read`` (the hand stops answering just before the press, so the
loop thread sits inside a serial read that is timing out). Baseline, in the same run: the bare
``SoftHand.open()`` on the same kind of port with nothing else running. Target: every press
within 20 ms; with ``--load 2 --rt 80`` (docs/rig-pc.md) the max under 5 ms.

``--load N`` runs N CPU-hog processes throughout. ``--rt PRIO`` runs each press as ``--rt``
does (``orchestrator.run.realtime_request``): the loop thread SCHED_FIFO at PRIO and the
presser -- named like the key reader it stands for -- one above it, so the product itself
gives the priorities.
"""

from __future__ import annotations

import argparse
import os
import random
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from _load import add_load_argument, cpu_load

from hardware import urls
from hardware.fsr.driver import FsrBoard
from hardware.qb import codec
from hardware.qb.driver import SoftHand
from hardware.sim import faults, registry
from hardware.sim.world import SimWorld
from orchestrator.control.clock import VirtualClock
from orchestrator.control.realtime import RealtimeSettings
from orchestrator.core.seeds import sim_participant_seed
from orchestrator.operator.inputs import OperatorInput
from orchestrator.operator.snapshot import SnapshotBox
from orchestrator.run.launch import execute, prepare_new, unique_rig_name
from orchestrator.run.realtime_request import KEY_READER_THREAD, RealtimePlan, wrap_around
from orchestrator.simulation import population
from orchestrator.simulation.operator import SimulatedOperator
from orchestrator.simulation.participant import SimulatedParticipant

OPEN_FRAME = codec.set_inputs(0, 0, 1)
TARGET_S = 0.020
TARGET_LOADED_S = 0.005  # with --load 2 --rt 80: real-time scheduling (docs/rig-pc.md)
STATES = ("ready", "holds", "jogging", "handshakes", "questionnaire", "suspended")
CONDITIONS = ("normal", "frozen-display", "blocked-read")

PROTOCOLS = {
    "step": """name: em_step
phases:
  - {kind: step, levels: [8000, 15000], hold_s: 1.5, repeats: 1, rest_s: 0.2}
""",
    "q0": """name: em_q0
phases:
  - {kind: calibrate_q0, mode: manual}
""",
    "study": """name: em_study
phases:
  - {kind: user_study, controllers: [C2], repetitions: 1, order: fixed, max_trial_s: 6}
""",
}
PROTOCOL_OF = {"ready": "step", "holds": "step", "suspended": "step", "jogging": "q0",
               "handshakes": "study", "questionnaire": "study"}


@dataclass
class Press:
    """One measured press."""

    state: str
    condition: str
    machine_state: str
    latency_s: float | None  # press -> the emergency path's open frame on the wire
    first_open_s: float | None  # press -> any open frame (the loop's own, when it is open)


def _reached(state: str, orch, rec) -> bool:
    sub = orch.sub_state
    handler = orch.handler
    if state == "ready":
        return sub == "ready"
    if state == "suspended":
        return sub == "suspended"
    if state == "questionnaire":
        return sub == "questions"
    if sub != "running" or handler is None:
        return False
    ran = rec.inputs.t - handler.t_start
    if state == "holds":
        return ran > 0.4
    if state == "jogging":
        return ran > 0.5
    return bool(rec.inputs.contact)  # handshakes


class _Agent(SimulatedOperator):
    """The simulated operator, which also tells the presser when the target state is on."""

    def __init__(self, participant, state: str, plans: dict, reached: threading.Event) -> None:
        super().__init__(participant)
        self.state = state
        self.plans = plans
        self.reached = reached
        self.orch = None

    def on_tick(self, orch, rec) -> None:
        self.orch = orch
        if self.state == "suspended" and orch.sub_state == "running" and orch.handler and (
            rec.inputs.t - orch.handler.t_start > 0.3 and not self.plans["board"].silent
        ):
            self.plans["board"].silence()
        if not self.reached.is_set() and _reached(self.state, orch, rec):
            self.reached.set()
        if self._sub == "suspended":
            return  # nobody confirms: the press comes while suspended
        super().on_tick(orch, rec)


def _frozen_display(box: SnapshotBox):
    """A live panel whose terminal never reads: its thread blocks in write (a frozen screen)."""
    from rich.console import Console

    from orchestrator.operator.display import LiveDisplay

    r, w = os.pipe()
    os.set_blocking(w, False)
    try:
        while True:  # fill the pipe: the panel's first write blocks for good
            os.write(w, b"\0" * 4096)
    except BlockingIOError:
        pass
    os.set_blocking(w, True)
    out = os.fdopen(w, "w", buffering=1)
    console = Console(file=out, force_terminal=True, width=100, height=30)
    display = LiveDisplay(box, console=console, refresh_hz=50.0, plain=False).start()

    def thaw() -> None:
        os.set_blocking(r, False)
        stop = threading.Event()

        def drain() -> None:
            while not stop.is_set():
                try:
                    os.read(r, 1 << 16)
                except BlockingIOError:
                    time.sleep(0.001)
                except OSError:
                    return

        t = threading.Thread(target=drain, daemon=True)
        t.start()
        display.stop(timeout_s=1.0)
        stop.set()
        t.join(1.0)
        for fd_close in (out.close, lambda: os.close(r)):
            try:
                fd_close()
            except OSError:
                pass

    return thaw


def one_press(root: Path, k: int, state: str, condition: str, rng: random.Random,
              prio: int = 0) -> Press:
    """One run, one press; returns what the wire saw."""
    participant = f"E{k:05d}"
    sessions = root / "sessions"
    path = root / f"{PROTOCOL_OF[state]}.yaml"
    if not path.exists():
        path.write_text(PROTOCOLS[PROTOCOL_OF[state]])
    q0_file = sessions / participant / "q0.json"
    q0_file.parent.mkdir(parents=True, exist_ok=True)
    q0_file.write_text('{"q0": 10000}\n')
    clock = VirtualClock()
    prepared = prepare_new(path, participant, sessions, clock, mode="dry-run")
    person = SimulatedParticipant(population.draw(participant,
                                                          sim_participant_seed(participant, 0)))
    world = SimWorld(clock, person, channels=3)
    name = unique_rig_name()
    world.register(name)
    plans = {"hand": faults.FaultPlan(f"qbsim://{name}?id=1", clock),
             "board": faults.FaultPlan(f"fsrsim://{name}?rate=100", clock)}
    hand = SoftHand(faults.register(f"{name}-hand", plans["hand"]), clock=clock)
    board = FsrBoard(faults.register(f"{name}-board", plans["board"]), clock=clock)
    writes: list[tuple[float, int]] = []
    plans["hand"].on_write = lambda data, t: writes.append((t, threading.get_ident())) if (
        data == OPEN_FRAME) else None
    reached = threading.Event()
    agent = _Agent(person, state, plans, reached)
    inputs = OperatorInput()
    box = SnapshotBox() if condition == "frozen-display" else None
    thaw = _frozen_display(box) if box is not None else None
    pressed: dict[str, object] = {}

    def presser() -> None:
        if not reached.wait(30.0):
            inputs.emergency("bench: target state never reached", "operator")
            return
        if condition == "blocked-read":
            plans["hand"].silence(block=True)
            time.sleep(rng.uniform(0.002, 0.030))  # the loop is now inside a timing-out read
        else:
            time.sleep(rng.uniform(0.0, 0.005))
        orch = agent.orch
        pressed["state"] = orch.model.state if orch is not None else "?"
        pressed["ident"] = threading.get_ident()
        pressed["t"] = time.perf_counter()
        inputs.emergency("operator pressed x", "operator")
        plans["hand"].recover()  # the hand answers again, so the run ends quickly

    thread = threading.Thread(target=presser, daemon=True, name=KEY_READER_THREAD)
    thread.start()
    plan = RealtimePlan(RealtimeSettings(priority=prio)) if prio else None
    try:
        execute(prepared, clock=clock, hand=hand, board=board, sessions_root=sessions,
                inputs=inputs, box=box, agent=agent, around=wrap_around(plan, None))
    finally:
        thread.join(5.0)
        registry.unregister(name)
        faults.unregister(f"{name}-hand")
        faults.unregister(f"{name}-board")
        if thaw is not None:
            thaw()
        prepared.session.close()
    t_press = pressed.get("t")
    if t_press is None:
        return Press(state, condition, "never reached", None, None)
    own = [t for t, who in writes if who == pressed["ident"] and t >= t_press]
    anyone = [t for t, _ in writes if t >= t_press]
    return Press(state, condition, str(pressed["state"]),
                 own[0] - t_press if own else None, anyone[0] - t_press if anyone else None)


def baseline(n: int = 200) -> np.ndarray:
    """Bare ``SoftHand.open()`` on a fault:// port over qbsim, nothing else running."""
    clock = VirtualClock()
    name = unique_rig_name()
    plan = faults.FaultPlan("qbsim://", clock)
    stamps: list[float] = []
    plan.on_write = lambda data, t: stamps.append(t)
    hand = SoftHand(faults.register(name, plan), clock=clock)
    hand.connect()
    out = []
    for _ in range(n):
        stamps.clear()
        t0 = time.perf_counter()
        hand.open()
        out.append(stamps[0] - t0)
    hand.close()
    faults.unregister(name)
    return np.array(out)


def measure(presses: int, seed: int = 1, root: Path | None = None,
            prio: int = 0) -> list[Press]:
    """``presses`` runs, states and conditions drawn at random (every state at least once)."""
    rng = random.Random(seed)
    plan = [(STATES[k % len(STATES)], CONDITIONS[(k // len(STATES)) % len(CONDITIONS)])
            for k in range(min(presses, len(STATES) * len(CONDITIONS)))]
    plan += [(rng.choice(STATES), rng.choice(CONDITIONS)) for _ in range(presses - len(plan))]
    rng.shuffle(plan)
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(root or tmp)
        out = []
        for k, (s, c) in enumerate(plan):
            for attempt in range(5):
                press = one_press(base, k * 10 + attempt, s, c, rng, prio)
                if press.machine_state not in ("completed", "aborted"):
                    break  # placed; else the run ended before the press: place it again
            out.append(press)
        return out


def _row(label: str, values: list[float]) -> str:
    if not values:
        return f"  {label:<28} (none)"
    a = np.array(values) * 1000
    return (f"  {label:<28} n={len(a):4d}  p50 {np.percentile(a, 50):6.3f}  "
            f"p99 {np.percentile(a, 99):6.3f}  max {a.max():6.3f} ms")


def main() -> int:
    urls.register()  # the emulated ports below (qbsim://, fsrsim://, fault://)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presses", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rt", type=int, default=0, metavar="PRIO",
                    help="each run as --rt PRIO runs it (loop SCHED_FIFO, presser above)")
    add_load_argument(ap)
    args = ap.parse_args()
    t0 = time.perf_counter()
    with cpu_load(args.load):
        base = baseline()
        results = measure(args.presses, args.seed, prio=args.rt)
    wall = time.perf_counter() - t0
    lat = [r.latency_s for r in results if r.latency_s is not None]
    missing = [r for r in results if r.latency_s is None]
    print(f"emergency path: {len(results)} presses in {wall:.1f} s (virtual-clock runs"
          f"{f', {args.load} CPU hogs' if args.load else ''}"
          f"{f', --rt {args.rt}' if args.rt else ''}; {os.cpu_count()} CPUs)")
    states = sorted({r.machine_state.rsplit(".", 1)[-1] for r in results})
    print(f"  machine states at the press: {', '.join(states)}")
    print(_row("all presses", lat))
    for c in CONDITIONS:
        print(_row(f"condition {c}", [r.latency_s for r in results
                                      if r.condition == c and r.latency_s is not None]))
    for s in STATES:
        print(_row(f"state {s}", [r.latency_s for r in results
                                  if r.state == s and r.latency_s is not None]))
    print(_row("any open frame after press", [r.first_open_s for r in results
                                               if r.first_open_s is not None]))
    print(_row("baseline: bare hand.open()", list(base)))
    if lat:
        print(f"  ratio max / baseline max: {max(lat) / base.max():.1f}x; "
              f"p99 / baseline p99: {np.percentile(lat, 99) / np.percentile(base, 99):.1f}x")
    within = sum(1 for x in lat if x <= TARGET_S)
    print(f"  within {TARGET_S * 1000:.0f} ms: {within}/{len(results)}"
          + (f"; {len(missing)} presses saw no open frame ({missing[:3]})" if missing else ""))
    ok = within == len(results)
    if args.load and not args.rt:
        print(f"  under load without --rt: judged on the {TARGET_S * 1000:.0f} ms target only "
              f"(the {TARGET_LOADED_S * 1000:.0f} ms one is for --load with --rt)")
    if args.load and args.rt and lat:
        ok &= max(lat) < TARGET_LOADED_S
        print(f"  max {max(lat) * 1000:.3f} ms under load (target < "
              f"{TARGET_LOADED_S * 1000:.0f} ms with --rt: "
              f"{'ok' if max(lat) < TARGET_LOADED_S else 'MISSED'})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
