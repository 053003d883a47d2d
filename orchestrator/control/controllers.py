"""The controller family of chapter 5: ``F_r = w*F_h + (1 - w)*F_int``, and the empirical P.

Pure: no I/O. ``w`` weighs the extrinsic part (the partner's force), ``F_int`` is the
robot's intrinsic force. P (5.1) sets a closure directly and ignores ``q0``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

# C2/C3 intrinsic forces (5.3), (5.4).
F_INT_LOW_N = 17.4
F_INT_HIGH_N = 34.2
# P (5.1): k spans q_ref over [0, q_max] for F_h in [0, 40 N] (the thesis found k empirically
# and does not print it; 19000 ticks / 40 N is our default, a protocol may set its own).
P_DEFAULT_K = 19000.0 / 40.0


@dataclass(frozen=True)
class Controller:
    """``F_r = w*F_h + (1 - w)*F_int`` with ``w`` in [0, 1]."""

    name: str
    w: float
    F_int: float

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


@dataclass(frozen=True)
class ProportionalController:
    """P (5.1): ``q_ref = k*F_h`` in ticks; no force map, no ``q0``."""

    name: str
    k: float = P_DEFAULT_K

    def __post_init__(self) -> None:
        if not (math.isfinite(self.k) and self.k > 0.0):
            raise ValueError(f"controller {self.name!r}: k must be > 0 ticks/N, got {self.k!r}")

    def q_ref(self, F_h: float) -> float:
        """The closure for the (delayed) human force ``F_h``."""
        return self.k * F_h


PRESETS: dict[str, Controller | ProportionalController] = {
    "P": ProportionalController("P", P_DEFAULT_K),
    "C1": Controller("C1", 1.0, 0.0),  # robot follower (5.2)
    "C2": Controller("C2", 0.0, F_INT_LOW_N),  # low open loop (5.3)
    "C3": Controller("C3", 0.0, F_INT_HIGH_N),  # high open loop (5.4)
    "C4": Controller("C4", 0.5, F_INT_LOW_N),  # combined low (5.6, 5.7)
    "C5": Controller("C5", 0.5, F_INT_HIGH_N),  # combined high (5.8, 5.9)
}


def controller_from_spec(name: str, spec: Mapping[str, Any]) -> Controller | ProportionalController:
    """Build a controller from a protocol entry: ``{preset: C4}``, ``{w, F_int}`` or ``{k}``."""
    keys = set(spec)
    if keys == {"preset"}:
        preset = spec["preset"]
        if preset not in PRESETS:
            raise ValueError(
                f"controller {name!r}: unknown preset {preset!r}; known: {', '.join(PRESETS)}"
            )
        base = PRESETS[preset]
        if isinstance(base, Controller):
            return Controller(name, base.w, base.F_int)
        return ProportionalController(name, base.k)
    if keys == {"w", "F_int"}:
        return Controller(name, float(spec["w"]), float(spec["F_int"]))
    if keys == {"k"}:
        return ProportionalController(name, float(spec["k"]))
    raise ValueError(
        f"controller {name!r}: expected {{preset}}, {{w, F_int}} or {{k}}, got keys {sorted(keys)}"
    )
