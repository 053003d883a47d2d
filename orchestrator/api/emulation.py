"""What a device plug-in's in-process emulator may sample of a dry run's simulated world
(docs/devices.md, "The emulators"). A module of its own, outside ``orchestrator.api``'s
``__init__``: the real rig's run path imports the API, and it must never import the
simulation (an import contract in pyproject.toml)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from hardware.base import Clock

__all__ = ["SimulatedWorld", "simulated_world"]


class SimulatedWorld(Protocol):
    """What a plug-in's in-process emulator may sample of a dry run's simulated world: its
    clock and the true force the participant's palm sees (newtons)."""

    @property
    def clock(self) -> Clock: ...
    def true_F_h(self, t: float) -> float: ...


def simulated_world(name: str) -> SimulatedWorld:
    """The simulated world registered under ``name`` (the ``world`` of ``Emulator.sim_url``);
    ``serial.SerialException`` naming the known worlds when there is none."""
    from hardware.sim import registry  # a dry run's business: the real rig never gets here

    rig = registry.lookup(name)
    world = rig.sensors
    if world is None or not hasattr(world, "true_F_h"):
        raise LookupError(f"the simulated rig {name!r} has no simulated world")
    return _World(rig.clock, world)


@dataclass(frozen=True, slots=True)
class _World:
    clock: Clock
    _world: object

    def true_F_h(self, t: float) -> float:
        return float(self._world.true_F_h(t))  # type: ignore[attr-defined]
