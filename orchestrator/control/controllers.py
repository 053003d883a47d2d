"""Controllers: the interface every controller implements, and the chapter-5 family.

Pure: no I/O. Each tick in contact a controller gets :class:`ControllerInputs` (the delayed
``F_h``, contact, the measured closure, the time since this contact began, ``q0``, the force
map and the closure limit) and returns one number: a target force ``F_r`` in N when its
``returns`` is ``"force"`` (the force map turns it into a closure), or a closure in ticks when
it is ``"closure"``. Either way the number passes the safety envelope (``modes.ControllerMode``
refuses what is not finite or out of range); a controller has no other path to the hand.

The thesis's controllers are the family ``F_r = w*F_h + (1 - w)*F_int`` (C1..C5) and the
empirical P (``q_ref = k*F_h``, 5.1). Other packages add controller types through the
``handshake.controllers`` entry points (``orchestrator/protocol/registry.py``, docs/plugins.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, Protocol

from hardware.base import DEVICE_Q_MAX
from orchestrator.control.force_map import ForceMap
from orchestrator.control.jsonvalue import JSON

# C2/C3 intrinsic forces (5.3), (5.4).
F_INT_LOW_N = 17.4
F_INT_HIGH_N = 34.2
# P (5.1): k spans q_ref over [0, q_max] for F_h in [0, 40 N] (the thesis found k empirically
# and does not print it; the closure limit over 40 N is our default, a protocol may set its own).
P_DEFAULT_K = DEVICE_Q_MAX / 40.0


@dataclass(slots=True)
class ControllerInputs:
    """What a controller sees in one tick of contact (forces in N, closures in ticks).

    One object per mode, updated in place every tick: a controller must not keep it.
    """

    F_h_delayed: float = 0.0
    contact: bool = False
    q_output: int = 0
    t_contact_s: float = 0.0  # seconds since this contact (handshake) began
    q0: float = 0.0
    force_map: ForceMap = field(default_factory=ForceMap)
    q_max: float = float(DEVICE_Q_MAX)  # the highest closure the envelope allows


class ControllerLaw(Protocol):
    """The interface: a name, what ``step`` returns, whether it needs ``q0``, and ``step``."""

    @property
    def name(self) -> str: ...
    @property
    def returns(self) -> Literal["force", "closure"]: ...
    @property
    def uses_q0(self) -> bool: ...

    def step(self, inp: ControllerInputs) -> float: ...


@dataclass(frozen=True)
class Controller:
    """``F_r = w*F_h + (1 - w)*F_int`` with ``w`` in [0, 1] (C1..C5 and custom weights)."""

    name: str
    w: float
    F_int: float
    returns: ClassVar[Literal["force", "closure"]] = "force"
    uses_q0: ClassVar[bool] = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.w) and 0.0 <= self.w <= 1.0):
            raise ValueError(
                f"controller {self.name!r}: weight w must be in [0, 1], got {self.w!r}"
            )
        if not (math.isfinite(self.F_int) and self.F_int >= 0.0):
            raise ValueError(
                f"controller {self.name!r}: F_int must be a force >= 0 N, got {self.F_int!r}"
            )

    def target(self, F_h: float) -> float:
        """The robot's target force for the (delayed) human force ``F_h``."""
        return self.w * F_h + (1.0 - self.w) * self.F_int

    def step(self, inp: ControllerInputs) -> float:
        return self.w * inp.F_h_delayed + (1.0 - self.w) * self.F_int


@dataclass(frozen=True)
class ProportionalController:
    """P (5.1): ``q_ref = k*F_h`` in ticks, saturating at the closure limit; no ``q0``."""

    name: str
    k: float = P_DEFAULT_K
    returns: ClassVar[Literal["force", "closure"]] = "closure"
    uses_q0: ClassVar[bool] = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.k) and self.k > 0.0):
            raise ValueError(f"controller {self.name!r}: k must be > 0 ticks/N, got {self.k!r}")

    def q_ref(self, F_h: float) -> float:
        """The closure for the (delayed) human force ``F_h``."""
        return self.k * F_h

    def step(self, inp: ControllerInputs) -> float:
        return min(self.k * inp.F_h_delayed, inp.q_max)


@dataclass(frozen=True)
class ControllerType:
    """A kind of controller a protocol can name: its parameters' JSON Schema (the properties
    of the YAML mapping besides ``type``) and how to build one from validated parameters."""

    name: str
    description: str
    properties: Mapping[str, JSON]  # JSON Schema, one fragment per parameter
    build: Callable[[str, Mapping[str, JSON]], ControllerLaw]
    required: tuple[str, ...] = ()
    requires_api: str | None = None  # the orchestrator.api version a plug-in needs, if any


PRESETS: dict[str, Controller | ProportionalController] = {
    "P": ProportionalController("P", P_DEFAULT_K),
    "C1": Controller("C1", 1.0, 0.0),  # robot follower (5.2)
    "C2": Controller("C2", 0.0, F_INT_LOW_N),  # low open loop (5.3)
    "C3": Controller("C3", 0.0, F_INT_HIGH_N),  # high open loop (5.4)
    "C4": Controller("C4", 0.5, F_INT_LOW_N),  # combined low (5.6, 5.7)
    "C5": Controller("C5", 0.5, F_INT_HIGH_N),  # combined high (5.8, 5.9)
}


def _preset(name: str, spec: Mapping[str, Any]) -> ControllerLaw:
    preset = spec["preset"]
    if preset not in PRESETS:
        raise ValueError(
            f"controller {name!r}: unknown preset {preset!r}; known: {', '.join(PRESETS)}"
        )
    base = PRESETS[preset]
    if isinstance(base, Controller):
        return Controller(name, base.w, base.F_int)
    return ProportionalController(name, base.k)


def number(params: Mapping[str, JSON], key: str) -> float:
    """A validated parameter as a float (the schema has checked it is a number)."""
    v = params[key]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError(f"{key} is not a number")
    return float(v)


FAMILY = ControllerType(
    "family", "F_r = w*F_h + (1 - w)*F_int (thesis ch. 5)",
    {"w": {"type": "number", "minimum": 0, "maximum": 1, "description": "weight of F_h"},
     "F_int": {"type": "number", "minimum": 0, "description": "intrinsic force, N"}},
    lambda name, p: Controller(name, number(p, "w"), number(p, "F_int")), ("w", "F_int"),
)
PROPORTIONAL = ControllerType(
    "proportional", "q_ref = k*F_h, no force map (thesis 5.1)",
    {"k": {"type": "number", "exclusiveMinimum": 0, "description": "P: ticks per newton"}},
    lambda name, p: ProportionalController(name, number(p, "k")), ("k",),
)
PRESET = ControllerType(
    "preset", "one of the thesis's controllers by name",
    {"preset": {"enum": list(PRESETS)}}, _preset, ("preset",),
)
BUILTIN_TYPES = (PRESET, FAMILY, PROPORTIONAL)


def shorthand_type(spec: Mapping[str, Any]) -> str | None:
    """The built-in type a mapping without ``type:`` means: {preset}, {w, F_int} or {k}."""
    keys = set(spec) - {"type"}
    for t in BUILTIN_TYPES:
        if keys == set(t.required):
            return t.name
    return None


def controller_from_spec(
    name: str, spec: Mapping[str, Any], types: Mapping[str, ControllerType] | None = None
) -> ControllerLaw:
    """Build a controller from a protocol entry: ``{preset: C4}``, ``{w, F_int}``, ``{k}`` or
    ``{type: NAME, ...}`` with ``NAME`` one of ``types`` (built-in and plug-in types)."""
    known = {t.name: t for t in BUILTIN_TYPES} if types is None else dict(types)
    params = {k: v for k, v in spec.items() if k != "type"}
    type_name = spec.get("type") or shorthand_type(spec)
    if type_name is None:
        raise ValueError(
            f"controller {name!r}: expected {{preset}}, {{w, F_int}}, {{k}} or {{type: ...}}, "
            f"got keys {sorted(spec)}"
        )
    if type_name not in known:
        raise ValueError(f"controller {name!r}: unknown type {type_name!r}; known: "
                         f"{', '.join(sorted(known))}")
    return known[type_name].build(name, params)
