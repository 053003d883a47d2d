"""How fast the simulated world runs under the dry run's call pattern.

Each simulated 10 ms: the board emulator asks ``adc_counts``, the hand emulator
``set_reference`` and ``measure`` (~300 calls per simulated second), while a C4-like loop
closes on the estimate, through user-study handshakes. Baseline, measured in the same run:
the bare ``MotorPlant`` answering the same hand calls with the same references (the part of
the world that is not ours to speed up). The dry run wants > 500x real time overall.

    python bench/sim_world.py [--seconds 600]
"""

from __future__ import annotations

import argparse
import time

from hardware.fsr.model import THESIS_FORCE_MAP
from hardware.sim.motor import MotorPlant
from hardware.sim.world import SimWorld
from orchestrator.control.clock import VirtualClock
from orchestrator.control.sensor_chain import SensorChain
from orchestrator.simulation import population
from orchestrator.simulation.participant import SimulatedParticipant


def run_world(seconds: float) -> tuple[float, list[int]]:
    """Wall time for ``seconds`` of simulated user study; the references it sent."""
    clock = VirtualClock()
    world = SimWorld(clock, SimulatedParticipant(population.draw("B01", 1)))
    chain = SensorChain()
    q0 = world.participant.profile.q0
    refs: list[int] = []
    world.set_task("handshakes", 0.0, "C4", planned=True)
    n = round(seconds * 100)
    start = time.perf_counter()
    for k in range(1, n + 1):
        t = k * 0.01
        clock.sleep_until(t)
        if world.participant.wants_trial_end(t):
            world.set_task("handshakes", t, "C4", planned=True)
        r = chain.evaluate(world.adc_counts(t))
        q_ref = round(q0 + THESIS_FORCE_MAP((17.4 + r.F_h) / 2)) if r.contact else 0
        world.set_reference(q_ref, t)
        world.measure(t)
        refs.append(q_ref)
    return time.perf_counter() - start, refs


def run_motor(refs: list[int]) -> float:
    """Wall time for the bare motor answering the same hand calls."""
    motor = MotorPlant()
    start = time.perf_counter()
    for k, q_ref in enumerate(refs, 1):
        t = k * 0.01
        motor.set_reference(q_ref, t)
        motor.measure(t)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=600.0, help="simulated seconds")
    args = parser.parse_args()
    wall_world, refs = run_world(args.seconds)
    wall_motor = run_motor(refs)
    calls = 3 * len(refs)
    print(f"simulated {args.seconds:.0f} s of user study, {calls} emulator calls")
    print(f"world (motor + participant + sensors + chain): {args.seconds / wall_world:8.0f}x "
          f"real time, {wall_world / calls * 1e6:5.2f} us per call")
    print(f"baseline: bare motor, same hand calls:          {args.seconds / wall_motor:8.0f}x "
          f"real time")
    print(f"ratio world / bare motor wall time: {wall_world / wall_motor:.2f}")


if __name__ == "__main__":
    main()
