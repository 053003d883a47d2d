"""What a kind's handler and its simulated operator see on the fast path: the same narrow views
(``RunContext``, ``OperateContext``) a dry run gives them, kept by plain attributes instead of
the state machine, the session files and the keyboard queue.

Every call a handler makes is what the orchestrator's would do, minus the files: a mode swap
takes effect next tick, the delay moves live in the delay line, q0 sets the envelope's
participant ceiling, notes are kept as the session's journal (the analysis reads the chosen
delay from it), and ``fail`` ends the participant's run.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from orchestrator.api.context import EventValue
from orchestrator.api.params import JSON
from orchestrator.control.controllers import ControllerLaw
from orchestrator.control.delay import DelayLine
from orchestrator.control.force_map import ForceMap
from orchestrator.control.modes import ControlMode
from orchestrator.control.q0_rules import Q0Rules
from orchestrator.control.safety import SafetyEnvelope
from orchestrator.simulation.participant import ParticipantProfile, SimulatedParticipant

if TYPE_CHECKING:
    from orchestrator.protocol.model import Protocol as ProtocolSpec

SOURCE = "simulated-operator"  # who pressed the keys, as the dry run's operator is named


class FastEvent:
    """One key press of the simulated operator (``orchestrator.api.Event``)."""

    __slots__ = ("kind", "value", "source")

    def __init__(self, kind: str, value: EventValue) -> None:
        self.kind, self.value, self.source = kind, value, SOURCE


class FastRunContext(Q0Rules):
    """The run as a handler sees it on the fast path (``orchestrator.api.RunContext``)."""

    def __init__(self, protocol: ProtocolSpec, force_map: ForceMap, delay: DelayLine,
                 controllers: dict[str, ControllerLaw], profile: ParticipantProfile) -> None:
        self.protocol = protocol
        self.force_map = force_map
        self.delay = delay
        self.controllers = controllers
        self.profile = profile
        self.envelope: SafetyEnvelope | None = None  # the running trial's
        self.next_mode: ControlMode | None = None  # set_mode's, swapped in at the next tick
        self.q0: int | None = None
        self.failed: str | None = None
        self.journal: list[dict[str, JSON]] = []
        self.manifest: dict[str, JSON] = {"participant": profile.participant_id}
        self.t = 0.0  # the tick being decided (the journal's time stamps)

    def set_mode(self, mode: ControlMode) -> None:
        self.next_mode = mode

    def set_delay(self, seconds: float) -> None:
        self.delay.tau_s = seconds

    def note(self, source: str, event: str, **details: JSON) -> None:
        self.journal.append({"t": round(self.t, 6), "source": source, "event": event,
                             **details})

    def update_manifest(self, **changes: JSON) -> None:
        self.manifest.update(changes)

    def controller(self, name: str) -> ControllerLaw:
        return self.controllers[name]

    def set_q0(self, q0: int, how: str) -> None:
        self.q0 = int(q0)
        if self.envelope is not None:
            self.envelope.set_participant(self.q0, self.force_map)
        self.note("operator" if how == "manual" else "loop", "q0_calibrated", q0=self.q0,
                  method=how)
        self.manifest["q0"] = self.q0

    def fail(self, reason: str) -> None:
        if self.failed is None:
            self.failed = reason

    def info(self, field: str) -> str | float | None:
        """What the simulated participant answers to a field a phase asks of them (as the dry
        run fills it in, ``InfoField.simulated_by``)."""
        for f in self.protocol.participant_info:
            if f.id == field and f.simulated_by is not None:
                value = getattr(self.profile, f.simulated_by, None)
                return value if isinstance(value, str | int | float) else None
        return None


class FastOperating:
    """What a kind's ``operate`` sees on the fast path (``orchestrator.api.OperateContext``):
    the running handler, the participant, the delay now; a key press goes straight to the
    handler's ``on_event``, as the dry run's queue delivers it in the same tick."""

    def __init__(self, trial: object, participant: SimulatedParticipant, delay: DelayLine,
                 dt_s: float, press: Callable[[FastEvent], None], *,
                 jog_interval_s: float, slider_interval_s: float) -> None:
        self.trial = trial
        self.participant = participant
        self._delay = delay
        self.dt_s = dt_s
        self.jog_interval_s = jog_interval_s
        self.slider_interval_s = slider_interval_s
        self.scratch: dict[str, float | str] = {}
        self._press = press
        self.now = 0.0
        self.due = 0.0  # no key before this time (``wait``)

    @property
    def delay_s(self) -> float:
        return float(self._delay.tau_s)

    def send(self, kind: str, value: EventValue = None) -> None:
        self._press(FastEvent(kind, value))

    def wait(self, seconds: float) -> None:
        self.due = self.now + seconds
