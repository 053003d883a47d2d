"""Handshake segmentation (6.1.1): a handshake is a run of Contact = 1."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from orchestrator.analysis.dataset import Trial


def runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and stop (exclusive) indices of the runs of True in ``mask``."""
    padded = np.concatenate(([False], np.asarray(mask, dtype=bool), [False]))
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return edges[0::2], edges[1::2]


@dataclass
class TrialHandshakes:
    """The handshakes of one trial: durations (s), mean F_h (N), and the sums behind them."""

    trial: Trial
    starts: np.ndarray
    stops: np.ndarray
    durations_s: np.ndarray
    mean_force_n: np.ndarray
    force_sum: float  # sum of F_h over in-contact samples
    n_contact: int  # in-contact samples
    # what rules.apply did (defaults: every stretch counted as it was)
    stretches: int = -1
    merged: int = 0
    dropped_short: int = 0
    uncounted: int = 0  # unterminated last stretches not counted (--count separators)
    contact_s: float | None = None
    all_durations_s: np.ndarray | None = None  # every stretch before the rules
    # after merging, what the minimum dropped and what the count rule left uncounted (the
    # duration figure draws them beside the handshakes)
    dropped_durations_s: np.ndarray | None = None
    uncounted_durations_s: np.ndarray | None = None
    sums: np.ndarray | None = None  # F_h summed over each stretch

    @property
    def count(self) -> int:
        return len(self.starts)

    @property
    def contact_seconds(self) -> float:
        """Total in-contact time of the samples kept."""
        return self.n_contact / self.trial.rate_hz if self.contact_s is None else self.contact_s


def segment(trial: Trial) -> TrialHandshakes:
    """Split one trial into handshakes; durations from time stamps, or samples / rate."""
    starts, stops = runs(trial.contact)
    n = stops - starts
    if trial.t is not None and len(trial.t):
        dt = 1.0 / trial.rate_hz
        durations = trial.t[stops - 1] - trial.t[starts] + dt
    else:
        durations = n / trial.rate_hz
    if len(starts):
        sums = np.add.reduceat(np.where(trial.contact, trial.F_h, 0.0), starts)
        means = sums / n
    else:
        sums = means = np.empty(0)
    return TrialHandshakes(trial, starts, stops, np.asarray(durations, float), means,
                           float(sums.sum()), int(n.sum()), sums=sums)


def summarise(items: Iterable[TrialHandshakes]) -> dict:
    """count, mean_duration_s, mean_force_n (over all in-contact samples), n_trials."""
    items = list(items)
    count = sum(h.count for h in items)
    n_contact = sum(h.n_contact for h in items)
    durations = np.concatenate([h.durations_s for h in items]) if items else np.empty(0)
    return {
        "count": int(count),
        "n_trials": len(items),
        "per_trial": count / len(items) if items else float("nan"),
        "mean_duration_s": float(durations.mean()) if count else float("nan"),
        "sd_duration_s": float(durations.std(ddof=1)) if count > 1 else float("nan"),
        "mean_force_n": sum(h.force_sum for h in items) / n_contact if n_contact else float("nan"),
        "contact_samples": int(n_contact),
    }


def grouped(items: Iterable[TrialHandshakes], key: str) -> dict[str, dict]:
    """``summarise`` per controller or participant (``key`` is a Trial attribute)."""
    groups: dict[str, list[TrialHandshakes]] = {}
    for h in items:
        groups.setdefault(str(getattr(h.trial, key)), []).append(h)
    return {k: summarise(v) for k, v in sorted(groups.items())}
