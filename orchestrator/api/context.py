"""What plug-in code sees of a run, as narrow typed views: the :class:`RunContext` a trial
handler uses, the :class:`OperateContext` a kind's simulated operator uses in a dry run, and
the read-only shapes of a planned trial, an operator event and an analysed trial.

A handler never touches hardware. Through its context it swaps the loop's control mode,
moves the delay, writes journal notes, reads and sets q0, looks up controllers and the
protocol, and ends the run on a fault — and nothing else.
"""

from __future__ import annotations

from collections.abc import Mapping, MutableMapping
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, TypeVar

import numpy as np
import numpy.typing as npt

from orchestrator.api.params import JSON
from orchestrator.control.controllers import ControllerLaw
from orchestrator.control.force_map import ForceMap
from orchestrator.control.modes import ControlMode

if TYPE_CHECKING:
    from orchestrator.protocol.model import Protocol as ProtocolSpec

H_co = TypeVar("H_co", covariant=True)
EventValue = float | int | str | None  # a key's value: a jog step, a delay step, an answer
Cell = float | int | str  # one value of a trial CSV's extra column


class Plan(Protocol):
    """One planned trial of the frozen schedule (``index`` is 1-based over the protocol)."""

    @property
    def index(self) -> int: ...
    @property
    def phase_name(self) -> str: ...
    @property
    def kind(self) -> str: ...
    @property
    def controller(self) -> str | None: ...
    @property
    def levels(self) -> tuple[int, ...]: ...
    @property
    def hold_s(self) -> float | None: ...
    @property
    def repetition(self) -> int: ...


class Event(Protocol):
    """One thing the operator did: ``kind`` (e.g. ``"confirm"``, ``"jog"``) and its value."""

    @property
    def kind(self) -> str: ...
    @property
    def value(self) -> EventValue: ...
    @property
    def source(self) -> str: ...


class Trial(Protocol):
    """One recorded trial as the analysis read it (what a kind's ``report`` gets)."""

    @property
    def path(self) -> Path: ...
    @property
    def participant(self) -> str: ...
    @property
    def kind(self) -> str: ...
    @property
    def controller(self) -> str: ...
    @property
    def index(self) -> int: ...
    @property
    def rate_hz(self) -> float: ...
    @property
    def F_h(self) -> npt.NDArray[np.float64]: ...
    @property
    def contact(self) -> npt.NDArray[np.bool_]: ...
    @property
    def columns(self) -> Mapping[str, npt.NDArray[np.float64]]: ...


class RunContext(Protocol):
    """The run as a trial handler sees it (``orchestrator.run.orchestrator.Orchestrator``)."""

    protocol: ProtocolSpec
    force_map: ForceMap

    def set_mode(self, mode: ControlMode) -> None:
        """Swap the loop's control mode (takes effect next tick)."""

    def set_delay(self, seconds: float) -> None:
        """Move the sensorimotor delay live."""

    def note(self, source: str, event: str, **details: JSON) -> None:
        """Write a journal line (``source``: operator, loop, safety, machine or timer)."""

    def update_manifest(self, **changes: JSON) -> None:
        """Change the session manifest (replaced atomically)."""

    def controller(self, name: str) -> ControllerLaw:
        """The controller the protocol defines under ``name``."""

    def require_q0(self) -> int:
        """The participant's q0; ends the run with a clear reason when there is none."""

    def q0_for(self, controller: str) -> int:
        """q0 for a controller (0 for one that does not use it)."""

    def set_q0(self, q0: int, how: str) -> None:
        """Keep a newly calibrated q0 for this run and the participant's later sessions."""

    def fail(self, reason: str) -> None:
        """End the run as aborted because of ``reason``."""

    def info(self, field: str) -> str | float | None:
        """The participant information ``field`` of this session (None if not asked)."""


class SimulatedPerson(Protocol):
    """What a kind's simulated operator may ask the simulated participant."""

    def delay_slider(self, current_delay_s: float) -> int:
        """+1 longer, -1 shorter, 0 leave the delay as it is."""

    def satisfied_with_delay(self, current_delay_s: float) -> bool:
        """Whether the delay felt now is the preferred one."""

    def wants_trial_end(self, t: float) -> bool:
        """Whether the planned handshakes are done and the hand is out."""

    def set_aim(self, target_n: float) -> None:
        """In an ``aim`` task: the force the participant squeezes from now on."""


class OperateContext(Protocol[H_co]):
    """What a kind's ``operate`` sees each tick of a dry run: the running trial's handler,
    the participant, the delay now, the tick's length, and keys to press."""

    @property
    def trial(self) -> H_co:
        """The handler of the running trial (the kind's own handler class)."""

    @property
    def participant(self) -> SimulatedPerson: ...

    @property
    def delay_s(self) -> float:
        """The sensorimotor delay the loop applies now."""

    @property
    def dt_s(self) -> float:
        """One control tick, seconds."""

    @property
    def jog_interval_s(self) -> float: ...

    @property
    def slider_interval_s(self) -> float: ...

    @property
    def scratch(self) -> MutableMapping[str, float | str]:
        """The kind's notes for this trial (empty when a trial starts)."""

    def send(self, kind: str, value: EventValue = None) -> None:
        """Press a key: an operator event of ``kind`` (and ``value``)."""

    def wait(self, seconds: float) -> None:
        """Do nothing more until ``seconds`` from now."""
