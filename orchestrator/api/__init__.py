"""The public API of handshake: everything a phase kind, a controller type or a script needs,
importable from ``orchestrator.api`` alone (docs/plugins.md shows each name in use). A script
that runs and analyses sessions uses ``orchestrator.scripting`` (docs/scripting.md), which sits
on top of the whole tool, so it is not part of this package, which the tool itself builds on.
Names not listed in ``__all__`` are internal and may change.

Plug-ins import from here and nowhere else in ``orchestrator``; the built-in kinds do the same
(an import contract in pyproject.toml holds both to it). Every signature is typed, and
``mypy --strict`` checks this package. ``API_VERSION`` is this interface's version: a plug-in
that needs a newer one sets ``requires_api`` on its kind or controller type and is refused,
with one line naming its package, by an older handshake.
"""

from hardware.base import DEVICE_Q_MAX
from orchestrator.api.context import (
    Cell,
    Event,
    EventValue,
    OperateContext,
    Plan,
    RunContext,
    SimulatedPerson,
    Trial,
)
from orchestrator.api.devices import (
    BoardStats,
    Clock,
    DeviceError,
    DeviceLostError,
    DeviceTimeoutError,
    Emulator,
    ForceModel,
    ForceReading,
    ForceSensor,
    GuardianOpen,
    Hand,
    HandKind,
    HandLimits,
    HandState,
    SensorKind,
    SensorSample,
    Settings,
)
from orchestrator.api.handler import HandshakeCounter, HoldSequence, TrialHandler, TrialOutcome
from orchestrator.api.kind import (
    API_VERSION,
    CheckContext,
    PhaseCheck,
    PhaseKind,
    PlanContext,
    PlanDraft,
    ReportSection,
)
from orchestrator.api.params import JSON, Param, PhaseSpec, Schema
from orchestrator.api.roles import AnalysisRole, Behaviour, Needs, Roles
from orchestrator.control.controllers import ControllerInputs, ControllerLaw, ControllerType
from orchestrator.control.force_map import ForceMap
from orchestrator.control.modes import (
    ControllerMode,
    ControlMode,
    HoldPosition,
    OpenHand,
    Ramp,
    TickInputs,
)
from orchestrator.control.record import TickRecord
from orchestrator.spec.draws import pseudorandom_levels, study_order
from orchestrator.spec.participant_info import InfoField
from orchestrator.spec.questions import THESIS_QUESTIONS, Question
from orchestrator.spec.yamldoc import Path_, label

__all__ = [
    # the version plug-ins can require
    "API_VERSION",
    # a phase kind: its spec, parameters, roles, plans, checks and report
    "PhaseKind", "PhaseSpec", "Param", "Roles", "Needs", "Behaviour", "AnalysisRole", "PlanDraft",
    "PlanContext", "CheckContext", "PhaseCheck", "ReportSection", "Trial", "Question",
    "InfoField",
    "THESIS_QUESTIONS", "pseudorandom_levels", "study_order", "JSON", "Schema", "Path_",
    "label", "DEVICE_Q_MAX",
    # its trials: the handler, what it sees of the run, and the loop's control modes
    "TrialHandler", "TrialOutcome", "HandshakeCounter", "HoldSequence", "RunContext", "Plan",
    "Event", "EventValue", "Cell", "TickRecord", "TickInputs", "ControlMode", "OpenHand",
    "HoldPosition", "Ramp", "ControllerMode", "ForceMap",
    # its dry run: what the simulated operator sees
    "OperateContext", "SimulatedPerson",
    # a device: a hand or a force sensor (docs/devices.md)
    "HandKind", "SensorKind", "Hand", "ForceSensor", "ForceModel", "ForceReading",
    "GuardianOpen", "Emulator", "Settings", "HandLimits", "HandState", "SensorSample",
    "BoardStats", "Clock", "DeviceError", "DeviceTimeoutError", "DeviceLostError",
    # a controller type
    "ControllerType", "ControllerLaw", "ControllerInputs",
]
