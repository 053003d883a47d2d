"""Control modes: what the state machine swaps into the loop. Each gives one tick's command.

Pure: no I/O. A mode only says what it wants; the safety envelope decides what is sent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from hardware.base import MotorState, SensorSample
from orchestrator.control.controllers import ControllerInputs, ControllerLaw
from orchestrator.control.force_map import ForceMap
from orchestrator.control.where import raised_at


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
    # each motor's state, for a hand with several (hardware.base.HandState.motors): empty for
    # a one-motor hand; read after the command, with q_output
    motors: tuple[MotorState, ...] = ()


@dataclass(slots=True)
class Command:
    """The wanted closure and, when a controller chose it, the target force ``F_r``.

    ``open_loop`` marks a closure the protocol fixed (step and pseudorandom holds, q0 jogging):
    the envelope clamps it to the device and protocol limits but not to the participant ceiling
    ``q0 + force_map(f_max_n)``, because those trials are what the force map is measured from.
    ``fault`` says why the mode could not give a command (a controller returned nonsense or
    raised): the envelope trips on it, so the hand opens and the reason is recorded; ``error``
    is the exception behind it, for the session's traceback file.
    """

    q_ref: float
    F_r: float | None = None
    open_loop: bool = False
    fault: str | None = None
    error: BaseException | None = None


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
    """A controller in contact, out of contact back to ``waiting_q``.

    The controller's number is checked before it becomes a command: a force must be finite and
    in ``[0, f_limit_n]`` (the F_h trip), a closure finite and in ``[0, q_max]``; anything else,
    or an exception, becomes a :attr:`Command.fault` and the envelope opens the hand.
    """

    def __init__(
        self,
        controller: ControllerLaw,
        force_map: ForceMap,
        q0: float,
        waiting_q: float = 0,
        f_limit_n: float = 80.0,
        q_max: float | None = None,
    ) -> None:
        self.controller = controller
        self.force_map = force_map
        self.q0 = float(q0)
        self.waiting_q = float(waiting_q)
        self.name = controller.name
        self.f_limit_n = float(f_limit_n)
        self._force = controller.returns == "force"
        self._inp = ControllerInputs(q0=self.q0, force_map=force_map)
        if q_max is not None:
            self._inp.q_max = float(q_max)
        self._contact_since: float | None = None

    def step(self, inp: TickInputs) -> Command:
        if not inp.contact:
            self._contact_since = None
            return Command(self.waiting_q)
        if self._contact_since is None:
            self._contact_since = inp.t
        c = self._inp
        c.F_h_delayed = inp.F_h_delayed
        c.contact = True
        c.q_output = inp.q_output
        c.t_contact_s = inp.t - self._contact_since
        try:
            value = self.controller.step(c)
        except Exception as exc:  # a plug-in's bug opens the hand like any other fault
            return Command(0.0, None, False, f"controller {self.name} raised "
                           f"{type(exc).__name__}: {str(exc)[:80]} (at {raised_at(exc)})", exc)
        if self._force:
            if not (isinstance(value, float | int) and 0.0 <= value <= self.f_limit_n):
                return Command(0.0, None, False, f"controller {self.name} returned F_r = "
                               f"{value!r}; allowed: 0 to {self.f_limit_n:g} N")
            return Command(self.force_map.q_ref(value, self.q0), value)
        if not (isinstance(value, float | int) and 0.0 <= value <= c.q_max):
            return Command(0.0, None, False, f"controller {self.name} returned q_ref = "
                           f"{value!r}; allowed: 0 to {c.q_max:g} ticks")
        return Command(value)
