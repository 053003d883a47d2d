"""Physical plausibility of recorded values: refuse or drop impossible rows, flag impossible
constant columns. Pure: arrays in, a verdict out (the reader turns it into ``file:line``).

A closure outside the device's range is impossible in a session (our driver clamps every
command), but the original ROS rig did not clamp: its files hold q_ref = -20 on idle rows and
references above the hand's limit, which the hand itself clamped. Those rows are read as
recorded and flagged (``flag_closures``); NaN, inf and negative forces are never real."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hardware.base import DEVICE_Q_MAX

#: closure of the SoftHand in encoder ticks (0 = open, DEVICE_Q_MAX = fully closed)
CLOSURE_RANGE = (0.0, float(DEVICE_Q_MAX))
FORCE_COLUMNS = ("FSR1", "FSR2", "FSR3", "F_h")
CLOSURE_COLUMNS = ("q_ref", "q_output")
#: a motor current beyond this (mA, either sign) is no SoftHand's: a column that holds one
#: constant value out here is not a current at all (the original delay files' fifth column)
CURRENT_LIMIT_MA = 10000.0
CURRENT_COLUMNS = ("current", "current_mA")


@dataclass
class Verdict:
    """Rows to keep, and why the first bad row is bad; ``dropped`` rows per reason."""

    keep: np.ndarray | None  # bool per row, None when every row is good
    first_row: int = -1  # 0-based data row of the first bad value
    first_reason: str = ""
    dropped: dict[str, int] = field(default_factory=dict)
    flagged: dict[str, int] = field(default_factory=dict)  # rows kept as recorded, per reason

    @property
    def n_dropped(self) -> int:
        return sum(self.dropped.values())


def _rule(name: str) -> tuple[str, float, float] | None:
    if name in FORCE_COLUMNS:
        return "a negative force", 0.0, np.inf
    if name in CLOSURE_COLUMNS:
        return (f"a closure outside {CLOSURE_RANGE[0]:.0f}-{CLOSURE_RANGE[1]:.0f} ticks",
                *CLOSURE_RANGE)
    return None


def check(columns: dict[str, np.ndarray], flag_closures: bool = False) -> Verdict:
    """NaN or inf anywhere, negative forces, closures outside ``CLOSURE_RANGE``; with
    ``flag_closures`` (the original rig's files) a finite closure outside the range is
    counted in ``flagged`` and its row kept."""
    bad_any: np.ndarray | None = None
    first, reason = -1, ""
    dropped: dict[str, int] = {}
    flagged: dict[str, int] = {}
    for name, values in columns.items():
        rule = _rule(name)
        lo, hi = (rule[1], rule[2]) if rule else (-np.inf, np.inf)
        if len(values) == 0:
            continue
        # the fast path: two reductions (NaN propagates into both, inf fails the bound)
        low, high = values.min(), values.max()
        if values.dtype.kind in "iu" or (np.isfinite(low) and np.isfinite(high)):
            if low >= lo and high <= hi:
                continue
        finite = np.isfinite(values)
        ok = finite if rule is None else finite & (values >= rule[1]) & (values <= rule[2])
        if ok.all():
            continue
        if flag_closures and name in CLOSURE_COLUMNS:
            flagged[f"{name}: {rule[0] if rule else 'out of range'}"] = int(
                (finite & ~ok).sum())
            ok = finite
            if ok.all():
                continue
        bad = ~ok
        row = int(np.argmax(bad))
        value = float(values[row])
        label = rule[0] if rule is not None else "out of range"
        why = (f"column {name!r}: {value} is not a finite number" if not finite[row]
               else f"column {name!r}: {value:g} is {label}")
        key = f"{name}: not finite" if not finite[row] else f"{name}: {label}"
        dropped[key] = dropped.get(key, 0) + int(bad.sum())
        if first < 0 or row < first:
            first, reason = row, why
        bad_any = bad if bad_any is None else bad_any | bad
    if bad_any is None:
        return Verdict(None, flagged=flagged)
    return Verdict(~bad_any, first, reason, dropped, flagged)


def impossible_constants(columns: dict[str, np.ndarray], in_contact: np.ndarray) -> list[str]:
    """Columns that hold one value in every in-contact row, and that value cannot be real."""
    flags = []
    for name in CURRENT_COLUMNS:
        values = columns.get(name)
        if values is None:
            continue
        first = int(np.argmax(in_contact)) if len(in_contact) == len(values) else 0
        if not len(values) or abs(float(values[first])) <= CURRENT_LIMIT_MA:
            continue  # a possible value: the column is no impossible constant (cheap exit)
        v = values[in_contact] if len(in_contact) == len(values) else values
        if len(v) > 1 and np.all(v == v[0]):
            flags.append(f"column {name!r} holds the constant {float(v[0]):.6g} in every "
                         f"in-contact row (a motor current beyond ±{CURRENT_LIMIT_MA:.0f} mA "
                         "is impossible): it is not a measurement")
    return flags
