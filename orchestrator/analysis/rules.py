"""Named rules that turn contact stretches into handshakes, and weight their means.

Pure: TrialHandshakes (one per trial, every contact stretch) in, TrialHandshakes of the
handshakes that count out; no I/O. The report prints the rules it used (docs/analysis.md
says why the defaults are what they are).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass, replace

import numpy as np

from orchestrator.analysis.errors import natural_key
from orchestrator.analysis.handshakes import TrialHandshakes

COUNTS = ("separators", "stretches")
DURATIONS = ("per-handshake", "total-over-count")
WEIGHTS = ("samples", "handshakes", "trials", "participants")
WEIGHT_TEXT = {
    "samples": "every in-contact sample weighs the same",
    "handshakes": "mean of the per-handshake means",
    "trials": "mean of the per-trial means",
    "participants": "mean of the per-participant means",
}


@dataclass(frozen=True)
class Rules:
    """How stretches of contact become handshakes, and how means are weighted."""

    count: str = "stretches"  # does a stretch that runs to the file's end count?
    duration: str = "per-handshake"
    weight: str = "participants"
    min_handshake_s: float = 0.2  # shorter stretches are dropped (fragments)
    merge_gap_s: float = 0.05  # stretches split by a shorter gap are one handshake
    recipe: str = "default"

    def describe(self) -> str:
        """One line for the report."""
        return (f"recipe {self.recipe}: count {self.count}, duration {self.duration}, "
                f"weight {self.weight} ({WEIGHT_TEXT[self.weight]}), minimum handshake "
                f"{self.min_handshake_s:g} s, merge gap {self.merge_gap_s:g} s")

    def as_dict(self) -> dict:
        return {**asdict(self), "weight_means": WEIGHT_TEXT[self.weight]}


RECIPES = {
    "default": Rules(),
    # 6.1.1: 1812 handshakes = the separator rows; 2.2 s = in-contact time / 1812;
    # 24.8 N = the mean of the 225 per-trial means; nothing merged or dropped
    "thesis": Rules(count="separators", duration="total-over-count", weight="trials",
                    min_handshake_s=0.0, merge_gap_s=0.0, recipe="thesis"),
}
#: what the thesis reports in 6.1.1, for the comparison sentence
THESIS_6_1_1 = {"count": 1812, "mean_duration_s": 2.2, "mean_force_n": 24.8}


def recipe(name: str, **overrides) -> Rules:
    """A named recipe with some rules changed (``None`` overrides are ignored)."""
    base = RECIPES[name]
    changes = {k: v for k, v in overrides.items() if v is not None}
    return replace(base, **changes, recipe=name if not changes else f"{name}, changed")


def apply(h: TrialHandshakes, rules: Rules) -> TrialHandshakes:
    """Merge stretches split by a short gap, drop short ones, keep those that count."""
    trial = h.trial
    n_rows = len(trial.contact)
    starts, stops = h.starts.copy(), h.stops.copy()
    dt = 1.0 / trial.rate_hz
    t = trial.t if trial.t is not None and len(trial.t) == n_rows else None

    def seconds(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # from sample a to b inclusive
        return (t[b] - t[a] + dt) if t is not None else (b - a + 1) * dt

    merged = 0
    if rules.merge_gap_s > 0 and len(starts) > 1:
        gap = seconds(stops[:-1], starts[1:] - 1)  # the samples without contact between
        join = gap < rules.merge_gap_s - 1e-12
        merged = int(join.sum())
        starts = starts[np.concatenate(([True], ~join))]
        stops = stops[np.concatenate((~join, [True]))]
    if merged:  # per-stretch sums from running sums, whatever the stretches became
        contact = trial.contact
        cs_n = np.concatenate(([0], np.cumsum(contact, dtype=np.int64)))
        cs_f = np.concatenate(([0.0], np.cumsum(np.where(contact, trial.F_h, 0.0))))
        n = cs_n[stops] - cs_n[starts]
        sums = cs_f[stops] - cs_f[starts]
    else:  # the stretches segment() found: every sample in them is in contact
        n = stops - starts
        sums = h.sums if h.sums is not None else h.mean_force_n * n
    durations = np.asarray(seconds(starts, stops - 1), float) if len(starts) else np.empty(0)
    long = durations >= rules.min_handshake_s - 1e-12
    terminated = stops < n_rows
    counted = long & (terminated | (rules.count == "stretches"))
    kept_n = int(n[long].sum())
    means = np.divide(sums, n, out=np.full(len(n), np.nan), where=n > 0)
    all_durations = (np.asarray(seconds(h.starts, h.stops - 1), float) if len(h.starts)
                     else np.empty(0))
    return TrialHandshakes(
        trial, starts[counted], stops[counted], durations[counted], means[counted],
        float(sums[long].sum()), kept_n, stretches=len(h.starts), merged=merged,
        dropped_short=int((~long).sum()), uncounted=int((long & ~counted).sum()),
        contact_s=kept_n * dt, all_durations_s=all_durations,
        dropped_durations_s=durations[~long], uncounted_durations_s=durations[long & ~counted])


def _mean(values: list[float]) -> float:
    v = np.asarray([x for x in values if np.isfinite(x)], float)
    return float(v.mean()) if len(v) else float("nan")


def _by(items: list[TrialHandshakes], key: str) -> dict[str, list[TrialHandshakes]]:
    groups: dict[str, list[TrialHandshakes]] = {}
    for h in items:
        groups.setdefault(str(getattr(h.trial, key)), []).append(h)
    return groups


def _force(items: list[TrialHandshakes]) -> float:
    n = sum(h.n_contact for h in items)
    return sum(h.force_sum for h in items) / n if n else float("nan")


def summarise(items: Iterable[TrialHandshakes], rules: Rules) -> dict:
    """Count, mean duration and mean F_h under ``rules``, with the n behind them."""
    items = list(items)
    count = sum(h.count for h in items)
    contact_s = sum(h.contact_seconds for h in items)
    w = rules.weight
    if w == "trials":
        groups = [[h] for h in items]
    elif w == "participants":
        groups = list(_by(items, "participant").values())
    else:
        groups = []
    if w == "samples":
        force = _force(items)
    elif w == "handshakes":
        force = _mean([m for h in items for m in h.mean_force_n])
    else:
        force = _mean([_force(g) for g in groups])
    durations = (np.concatenate([h.durations_s for h in items]) if len(items) > 1
                 else items[0].durations_s if items else np.empty(0))
    if rules.duration == "total-over-count":
        duration = contact_s / count if count else float("nan")
    elif w in ("samples", "handshakes"):
        duration = float(durations.mean()) if count else float("nan")
    else:
        duration = _mean([float(np.concatenate([h.durations_s for h in g]).mean())
                          if sum(h.count for h in g) else float("nan") for g in groups])
    return {
        "count": int(count),
        "n_trials": len(items),
        "n_participants": len({h.trial.participant for h in items}),
        "per_trial": count / len(items) if items else float("nan"),
        "mean_duration_s": duration,
        "sd_duration_s": float(durations.std(ddof=1)) if count > 1 else float("nan"),
        "mean_force_n": force,
        "contact_s": float(contact_s),
        "contact_samples": int(sum(h.n_contact for h in items)),
        "weight": w,
    }


def grouped(items: Iterable[TrialHandshakes], key: str, rules: Rules) -> dict[str, dict]:
    """``summarise`` per controller or participant, in natural order (2 before 10)."""
    groups = _by(list(items), key)
    return {k: summarise(groups[k], rules) for k in sorted(groups, key=natural_key)}


def fragments(items: Iterable[TrialHandshakes]) -> dict:
    """What the stretches looked like before the rules: how many were fragments."""
    items = list(items)
    d = np.concatenate([h.durations_s if h.all_durations_s is None else h.all_durations_s
                        for h in items]) if items else np.empty(0)
    return {
        "stretches": int(len(d)),
        "at_most_10_ms": int((d <= 0.010 + 1e-9).sum()),
        "under_0_1_s": int((d < 0.1 - 1e-9).sum()),
        "shortest_s": float(d.min()) if len(d) else float("nan"),
        "merged": sum(h.merged for h in items),
        "dropped_short": sum(h.dropped_short for h in items),
        "unterminated_not_counted": sum(h.uncounted for h in items),
    }
