"""The conformance kit's simulated world (orchestrator.api.testing): the dry run's own world
(hardware.sim.world) with a steady grip in the robot hand instead of a simulated participant,
registered under a fresh name so a device's in-process emulator (``Emulator.sim_url``) can
sample it."""

from __future__ import annotations

import itertools
import math
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from hardware.base import DEVICE_Q_MAX
from hardware.clock import VirtualClock
from hardware.sim import registry
from hardware.sim.world import SimWorld

GRIP_N = 4.0  # the grip's mean force on the palm (N) ...
SWING_N = 2.0  # ... swinging this much either way ...
PERIOD_S = 2.0  # ... with this period: slow against any sample rate
Q0_SHARE = 0.9  # the hand meets the grip at 90 % of the travel: the kit's moves stay short of it
_names = itertools.count()


@dataclass(frozen=True)
class _Profile:
    participant_id: str = "conformance-kit"
    seed: int = 0
    q0: float = Q0_SHARE * DEVICE_Q_MAX
    fsr1_share: float = 0.5
    fsr3_share: float = 0.3


class SteadyGrip:
    """A hand that stays in and squeezes ``GRIP_N +- SWING_N`` whatever the robot does."""

    step_s = 0.005

    def __init__(self) -> None:
        self.profile = _Profile()
        self._lock = threading.RLock()

    def bind(self, advance_world: Callable[[float], None]) -> threading.RLock:
        return self._lock

    def hand_in(self, t: float) -> bool:
        return True

    def step(self, t: float, F_felt: float, hand_in: bool | None = None) -> float:
        return squeeze(t)

    def set_task(self, kind: str, t: float, controller: str | None = None,
                 planned: bool = False) -> None:
        return None

    def handshake_log(self, t: float) -> list[tuple[float, float]]:
        return []


def squeeze(t: float) -> float:
    """The grip's force at ``t`` (N)."""
    return GRIP_N + SWING_N * math.sin(2.0 * math.pi * t / PERIOD_S)


@dataclass
class KitWorld:
    """A registered world: its name (the ``world`` of ``sim_url``), clock and physics."""

    name: str
    clock: VirtualClock
    world: SimWorld


@contextmanager
def kit_world(channels: int = 3) -> Iterator[KitWorld]:
    """A simulated world on a virtual clock, registered for the length of the block."""
    clock = VirtualClock(start=1.0)
    world = SimWorld(clock, SteadyGrip(), channels=max(3, channels))
    name = f"conformance-kit-{next(_names)}"
    world.register(name)
    try:
        yield KitWorld(name, clock, world)
    finally:
        registry.unregister(name)
