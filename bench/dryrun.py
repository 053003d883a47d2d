"""Dry-run speed: a whole user-study dry run for one participant on the virtual clock.

Prints simulated seconds per wall second (target: >= 500x real time) and, measured in the same
run, the same figure for the bare control loop over the same emulated devices with no session
files and no state machine — the ceiling the drivers and emulators allow.

    python bench/dryrun.py [--protocol protocols/user_study.yaml] [--participants N]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator.cli import main as handshake  # noqa: E402

TARGET = 500.0


def dry_run(protocol: Path, participant: str, root: Path) -> tuple[float, float]:
    """(simulated seconds, wall seconds) of one dry run."""
    t0 = time.perf_counter()
    code = handshake(["dry-run", str(protocol), "--participant", participant,
                      "--sessions", str(root), "--quiet"])
    wall = time.perf_counter() - t0
    if code != 0:
        raise SystemExit(f"dry run exited with {code}")
    session = next((root / participant).glob("*-*"))
    last = json.loads((session / "journal.jsonl").read_text().splitlines()[-1])
    return float(last["t"]), wall


def bare_loop(seconds: float) -> tuple[float, float]:
    """(simulated, wall) seconds of the control loop alone over the same emulated rig."""
    from hardware.fsr.driver import FsrBoard
    from hardware.qb.driver import SoftHand
    from hardware.sim.participant import ParticipantProfile, SimulatedParticipant
    from hardware.sim.world import SimWorld
    from orchestrator.control.clock import VirtualClock
    from orchestrator.control.controllers import PRESETS
    from orchestrator.control.delay import DelayLine
    from orchestrator.control.force_map import ForceMap
    from orchestrator.control.loop import ControlLoop
    from orchestrator.control.modes import ControllerMode
    from orchestrator.control.safety import SafetyEnvelope, SafetyLimits
    from orchestrator.control.sensor_chain import SensorChain

    clock = VirtualClock()
    participant = SimulatedParticipant(ParticipantProfile.draw("bench", 1))
    world = SimWorld(clock, participant)
    world.register("bench")
    participant.set_task("user_study", 0.0, controller="C4")
    hand = SoftHand("qbsim://bench", clock=clock)
    board = FsrBoard("fsrsim://bench?rate=100", clock=clock)
    hand.connect()
    board.connect()
    hand.activate()
    envelope = SafetyEnvelope(SafetyLimits(), hand.limits)
    fmap = ForceMap()
    envelope.set_participant(participant.profile.q0, fmap)
    loop = ControlLoop(clock=clock, rate_hz=100, hand=hand, board=board, chain=SensorChain(),
                       delay=DelayLine(0.12), envelope=envelope,
                       mode=ControllerMode(PRESETS["C4"], fmap, participant.profile.q0))
    t_sim0 = clock.now()
    t0 = time.perf_counter()
    loop.run(max_ticks=int(seconds * 100))
    wall = time.perf_counter() - t0
    return clock.now() - t_sim0, wall


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--protocol", type=Path, default=ROOT / "protocols" / "user_study.yaml")
    parser.add_argument("--participants", type=int, default=1)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        sim = wall = 0.0
        for k in range(args.participants):
            s, w = dry_run(args.protocol, f"bench{k:02d}", Path(tmp))
            sim, wall = sim + s, wall + w
    speed = sim / wall
    bsim, bwall = bare_loop(60.0)
    bare = bsim / bwall
    print(f"user-study dry run: {sim:.0f} simulated s in {wall:.2f} wall s "
          f"= {speed:.0f}x real time (target {TARGET:.0f}x: {speed / TARGET:.2f} of it)")
    print(f"bare loop over the same emulated rig: {bare:.0f}x real time; "
          f"the dry run runs at {speed / bare:.2f} of the bare loop's speed")
    return 0 if speed >= TARGET else 1


if __name__ == "__main__":
    raise SystemExit(main())
