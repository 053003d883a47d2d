"""A small closed loop for the simulator tests: what the orchestrator does, cut to the bone.

Each tick at ``rate_hz``: read the ADC counts, estimate F_h and contact with the real
SensorChain, delay F_h by ``delay_s``, command ``q_ref = q0 + force_map(F_r)`` with
``F_r = w * F_h_delayed + (1 - w) * F_int`` in contact and the hand open otherwise.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

from hardware.fsr.driver import FsrBoard
from hardware.fsr.model import THESIS_FORCE_MAP
from hardware.qb.driver import SoftHand
from hardware.sim import registry
from hardware.sim.world import SimWorld
from orchestrator.control.clock import VirtualClock
from orchestrator.control.sensor_chain import SensorChain
from orchestrator.simulation import population
from orchestrator.simulation.participant import SimulatedParticipant

CONTROLLERS = {  # name -> (w, F_int), docs/model.md chapter 5
    "C1": (1.0, 0.0),
    "C2": (0.0, 17.4),
    "C3": (0.0, 34.2),
    "C4": (0.5, 17.4),
    "C5": (0.5, 34.2),
}


@dataclass
class Trace:
    t: list[float] = field(default_factory=list)
    raw: list[tuple[int, ...]] = field(default_factory=list)
    F_h: list[float] = field(default_factory=list)
    contact: list[bool] = field(default_factory=list)
    q: list[int] = field(default_factory=list)
    current: list[int] = field(default_factory=list)
    true_F_h: list[float] = field(default_factory=list)


def make_world(participant_id: str = "P01", seed: int = 7, **kwargs) -> SimWorld:
    profile = population.draw(participant_id, seed)
    return SimWorld(VirtualClock(), SimulatedParticipant(profile), **kwargs)


@contextmanager
def emulated_rig(
    participant_id: str, seed: int, name: str, *, channels: int = 3
) -> Iterator[tuple[SimWorld, SoftHand, FsrBoard]]:
    """A world behind the production drivers on ``qbsim://NAME`` and ``fsrsim://NAME`` at
    100 Hz, connected with the hand activated; closed and unregistered afterwards."""
    world = make_world(participant_id, seed, channels=channels)
    name = world.register(name)
    hand = SoftHand(f"qbsim://{name}?id=1", clock=world.clock)
    board = FsrBoard(f"fsrsim://{name}?rate=100&channels={channels}", clock=world.clock,
                     rate_hz=100, channels=channels)
    try:
        hand.connect()
        hand.activate()
        board.connect()
        yield world, hand, board
    finally:
        board.close()
        hand.close()
        registry.unregister(name)


def run_closed_loop(
    world: SimWorld,
    controller: str,
    until,
    *,
    max_s: float = 120.0,
    rate_hz: float = 100.0,
    delay_s: float = 0.12,
    f_max: float = 40.0,
    trace: Trace | None = None,
) -> Trace:
    """Tick until ``until(t)`` is true (or ``max_s`` passed); the clock ends where it stopped."""
    w, F_int = CONTROLLERS[controller]
    chain = SensorChain()
    clock = world.clock
    q0 = world.participant.profile.q0
    lag = max(1, round(delay_s * rate_hz))
    history: deque[float] = deque([0.0] * lag, maxlen=lag)
    trace = trace if trace is not None else Trace()
    dt = 1.0 / rate_hz
    t_end = clock.now() + max_s
    k0 = round(clock.now() * rate_hz)
    k = 0
    while True:
        k += 1
        t = (k0 + k) * dt
        clock.sleep_until(t)
        raw = world.adc_counts(t)
        reading = chain.evaluate(raw)
        delayed = history[0]
        history.append(reading.F_h)
        if reading.contact:
            F_r = min(w * delayed + (1.0 - w) * F_int, f_max)
            q_ref = round(q0 + THESIS_FORCE_MAP(F_r))
        else:
            q_ref = 0
        world.set_reference(q_ref, t)
        q, ma = world.measure(t)
        trace.t.append(t)
        trace.raw.append(raw)
        trace.F_h.append(reading.F_h)
        trace.contact.append(reading.contact)
        trace.q.append(q)
        trace.current.append(ma)
        trace.true_F_h.append(world.true_F_h(t))
        if until(t) or t >= t_end:
            return trace


def contact_runs(trace: Trace) -> list[tuple[float, float, float]]:
    """(start, end, mean F_h) of each run of contact = 1, as the analysis segments handshakes."""
    runs = []
    start = None
    forces: list[float] = []
    for t, c, f in zip(trace.t, trace.contact, trace.F_h, strict=True):
        if c and start is None:
            start, forces = t, []
        if c:
            forces.append(f)
        elif start is not None:
            runs.append((start, t, sum(forces) / len(forces)))
            start = None
    return runs
