"""The typed protocol: frozen dataclasses for the parts every protocol has, and their defaults
(the thesis's values). Each phase kind's spec and defaults live in its own module in
``orchestrator/phases/``."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from orchestrator.control.realtime import RealtimeSettings  # the `realtime:` section
from orchestrator.spec.defaults import CORE_DEFAULTS  # noqa: F401 - re-exported
from orchestrator.spec.lsl import LslSettings  # the `lsl:` block
from orchestrator.spec.participant_info import InfoField

if TYPE_CHECKING:
    from orchestrator.api import PhaseKind
    from orchestrator.protocol.registry import Registry


@dataclass(frozen=True, slots=True)
class HandPortSpec:
    """Where the SoftHand is and how to talk to it."""

    url: str
    id: int
    baudrate: int
    timeout_s: float
    retries: int


@dataclass(frozen=True, slots=True)
class SensorPortSpec:
    """Where the FSR board is; ``channels`` counts the analog channels it streams."""

    url: str
    baudrate: int
    rate_hz: float
    channels: int


@dataclass(frozen=True, slots=True)
class HardwareSpec:
    hand: HandPortSpec
    sensors: SensorPortSpec


@dataclass(frozen=True, slots=True)
class FsrSpec:
    """Per-sensor chain (divider RM, noise floor) and the cubic gram-force sum -> F_h (2.6)."""

    rm_ohm: float
    noise_counts: int
    cubic: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class CalibrationSpec:
    """Calibration data: contact threshold, FSR chain, force map (4.6) and q0 per hand size."""

    contact_threshold_n: float
    fsr: FsrSpec
    force_map: tuple[float, float, float]  # F_r [N] -> q_ref - q0 [ticks]; a3, a2, a1
    q0_by_hand_size: dict[int, int]


@dataclass(frozen=True, slots=True)
class SafetySpec:
    """Limits the safety envelope enforces on every command."""

    q_max: int
    f_max_n: float
    rate_limit_ticks_per_s: float
    f_h_trip_n: float
    current_trip_ma: float
    sensor_watchdog_s: float
    guardian_timeout_s: float = 0.150  # heartbeat silence before the guardian opens the hand




@dataclass(frozen=True, slots=True)
class ControllerSpec:
    """A controller the protocol defines: its type (``preset``, ``family``, ``proportional``
    or a plug-in's) and that type's parameters, as validated by the type's own schema."""

    name: str
    type: str
    params: dict[str, Any] = field(default_factory=dict)

    def mapping(self) -> dict[str, Any]:
        """The YAML mapping this spec came from (for ``controller_from_spec``)."""
        return {"type": self.type, **self.params}


@dataclass(frozen=True, slots=True)
class Protocol:
    """A validated protocol file, with its exact text and hash for the session manifest."""

    name: str
    description: str
    path: Path
    text: str
    sha256: str
    hardware: HardwareSpec
    rate_hz: float
    delay_s: float
    calibration: CalibrationSpec
    safety: SafetySpec
    controllers: dict[str, ControllerSpec]
    phases: tuple[Any, ...]  # each a phase kind's spec (orchestrator/phases/)
    participant_info: tuple[InfoField, ...] = ()  # asked before the session
    realtime: RealtimeSettings = RealtimeSettings()  # the `realtime:` section (docs/rig-pc.md)
    lsl: LslSettings = LslSettings()  # the ``lsl:`` block (docs/lab-integration.md)
    # the rig's devices as kinds (orchestrator.devices.chosen.RigDevices), set when the rig
    # profile's layers are applied (rigfile.layers); None: from hardware: and calibration:
    devices: Any = None
    # each phase's kind, resolved once when the protocol was built (same order as phases),
    # and the registry it came from (its controller types; the roles of the other kinds)
    kinds: tuple[PhaseKind, ...] = field(default=(), compare=False, repr=False)
    registry: Registry | None = field(default=None, compare=False, repr=False)

    def phase(self, name: str) -> Any:
        """The phase called ``name`` (KeyError if none)."""
        for p in self.phases:
            if p.name == name:
                return p
        raise KeyError(name)

    def kind_of(self, phase_name: str) -> PhaseKind:
        """The kind of the phase called ``phase_name``, as resolved at build (KeyError if
        none)."""
        for p, kind in zip(self.phases, self.kinds, strict=True):
            if p.name == phase_name:
                return kind
        raise KeyError(phase_name)

    @property
    def plugins(self) -> Registry:
        """The registry the protocol was built with (every kind and controller type)."""
        if self.registry is None:
            raise ValueError(f"protocol {self.name!r} was built without a registry")
        return self.registry

