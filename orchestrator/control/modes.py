"""Control modes: what the state machine swaps into the loop. Each gives one tick's command.

Pure: no I/O. A mode only says what it wants; the safety envelope decides what is sent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from hardware.base import SensorSample
from orchestrator.control.controllers import Controller, ProportionalController
from orchestrator.control.force_map import ForceMap


@dataclass(slots=True)
class TickInputs:
    """Everything a mode and the envelope see in one tick (forces in N, closures in ticks)."""

    t: float
    sample: SensorSample | None
    fsr_n: tuple[float, float, float]
    F_h: float
    F_h_delayed: float
    contact: bool
    q_output: int
    current_ma: int


@dataclass(slots=True)
class Command:
    """The wanted closure and, when a controller chose it, the target force ``F_r``.

    ``open_loop`` marks a closure the protocol fixed (step and pseudorandom holds, q0 jogging):
    the envelope clamps it to the device and protocol limits but not to the participant ceiling
    ``q0 + force_map(f_max_n)``, because those trials are what the force map is measured from.
    """

    q_ref: float
    F_r: float | None = None
    open_loop: bool = False


class ControlMode(Protocol):
    """One tick's wanted command from the inputs."""

    name: str

    def step(self, inp: TickInputs) -> Command: ...


class OpenHand:
    """``q_ref = 0``: the start and the end of every experiment."""

    name = "open"

    def step(self, inp: TickInputs) -> Command:
        return Command(0.0)


class HoldPosition:
    """Hold a fixed closure (step and pseudorandom holds, manual q0 jogging)."""

    def __init__(self, q: float, name: str = "hold") -> None:
        self.q = float(q)
        self.name = name

    def step(self, inp: TickInputs) -> Command:
        return Command(self.q, None, True)


class Ramp:
    """Move from ``start_q`` to ``target_q`` at ``speed_ticks_per_s`` from ``t0``, then hold.

    The automatic q0 calibration closes slowly this way until contact.
    """

    name = "ramp"

    def __init__(
        self, start_q: float, target_q: float, speed_ticks_per_s: float, t0: float
    ) -> None:
        if not (math.isfinite(speed_ticks_per_s) and speed_ticks_per_s > 0.0):
            raise ValueError(f"ramp speed must be > 0 ticks/s, got {speed_ticks_per_s!r}")
        self.start_q = float(start_q)
        self.target_q = float(target_q)
        self.speed = float(speed_ticks_per_s)
        self.t0 = float(t0)

    def position(self, t: float) -> float:
        """The ramp's closure at time ``t``."""
        travel = self.speed * max(0.0, t - self.t0)
        span = self.target_q - self.start_q
        if travel >= abs(span):
            return self.target_q
        return self.start_q + math.copysign(travel, span)

    def finished(self, t: float) -> bool:
        """True once the ramp has reached its target."""
        return self.position(t) == self.target_q

    def step(self, inp: TickInputs) -> Command:
        return Command(self.position(inp.t), None, True)


class ControllerMode:
    """A chapter-5 controller: in contact, ``F_r = controller(F_h delayed)`` through the force
    map (or ``k*F_h`` for P); out of contact, back to ``waiting_q``."""

    def __init__(
        self,
        controller: Controller | ProportionalController,
        force_map: ForceMap,
        q0: float,
        waiting_q: float = 0,
    ) -> None:
        self.controller = controller
        self.force_map = force_map
        self.q0 = float(q0)
        self.waiting_q = float(waiting_q)
        self.name = controller.name

    def step(self, inp: TickInputs) -> Command:
        if not inp.contact:
            return Command(self.waiting_q)
        c = self.controller
        if isinstance(c, ProportionalController):
            return Command(c.q_ref(inp.F_h_delayed))
        F_r = c.target(inp.F_h_delayed)
        return Command(self.force_map.q_ref(F_r, self.q0), F_r)
