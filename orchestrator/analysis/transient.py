"""The transient filter of step and pseudorandom trials (4.2.2, 4.3.2), and the per-step
participant averages (4.4).

A hold is found from the commanded ``level`` column when the trial has one, else from q_ref:
a plateau of constant q_ref lasting at least ``min_plateau_s``;
the hold starts where q_ref left the previous plateau (the rate-limited ramp belongs to the
transient) and ends where it leaves its own. Holds at q_ref = 0 (start and end) are no steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from orchestrator.analysis.dataset import Trial
from orchestrator.analysis.handshakes import runs

DEFAULT_TW_S = 1.0
# A step whose F_h varies less than this over the whole hold (a level short of the hand, where
# F_h is 0 but for a stray count) has no transient to remove: its share is not defined.
MIN_STEP_STD_N = 0.1


@dataclass
class Hold:
    """One step of a trial: its q_ref level, its samples, the time since it was commanded."""

    trial: Trial
    step: int  # position among the trial's holds, 0-based
    level: float  # q_ref of the plateau (ticks)
    start_s: float  # when the hold began, on the trial's time base
    since_s: np.ndarray  # time since the hold began, per sample
    F_h: np.ndarray

    def after(self, tw_s: float) -> np.ndarray:
        """F_h with the first ``tw_s`` seconds dropped (the transient filter)."""
        return self.F_h[self.since_s >= tw_s - 1e-9]


def find_holds(trial: Trial, min_plateau_s: float = 0.5) -> list[Hold]:
    """The holds of a step or pseudorandom trial (see module docstring).

    When the trial CSV carries the commanded ``level`` (the session writer adds it), holds
    are its runs: two levels above the participant's ceiling are clamped to the same q_ref
    and would merge if found from q_ref alone. A hold's ``level`` is the q_ref it reached.
    """
    if trial.q_ref is None or len(trial.q_ref) < 2:
        return []
    q = trial.q_ref
    t = trial.t if trial.t is not None else np.arange(len(q)) / trial.rate_hz
    commanded = trial.columns.get("level")
    if commanded is not None and len(commanded) == len(q):
        change = np.flatnonzero(commanded[1:] != commanded[:-1]) + 1
        bounds = np.concatenate(([0], change, [len(q)]))
        return [Hold(trial, k, float(q[b - 1]), float(t[a]), t[a:b] - t[a], trial.F_h[a:b])
                for k, (a, b) in enumerate(
                    (a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True)
                    if commanded[a] != 0.0)]
    same = np.concatenate(([True], q[1:] == q[:-1]))
    # plateau = a run of samples equal to their predecessor, plus the sample opening it
    starts, stops = runs(same)
    starts = np.maximum(starts - 1, 0)
    dt = 1.0 / trial.rate_hz
    long = (t[stops - 1] - t[starts] + dt) >= min_plateau_s
    starts, stops = starts[long], stops[long]
    holds: list[Hold] = []
    begin = 0
    for a, b in zip(starts, stops, strict=True):
        level = float(q[a])
        if level != 0.0:
            holds.append(Hold(trial, len(holds), level, float(t[begin]),
                              t[begin:b] - t[begin], trial.F_h[begin:b]))
        begin = b
    return holds


def std_curve(hold: Hold, tws: np.ndarray) -> np.ndarray:
    """std of F_h over the rest of the hold for each TW (NaN when < 2 samples remain)."""
    out = np.full(len(tws), np.nan)
    for i, tw in enumerate(tws):
        rest = hold.after(tw)
        if len(rest) >= 2:
            out[i] = np.std(rest, ddof=1)
    return out


@dataclass
class TransientResult:
    """std-of-F_h-vs-TW per step and averaged, and the share of the std removed at TW."""

    kind: str
    tws: np.ndarray
    steps: list[int]
    levels: list[float]
    curves: np.ndarray  # (steps, tws), mean over trials of each step's std
    mean_curve: np.ndarray
    tw_s: float
    share_removed: float  # mean over steps of 1 - std(TW)/std(0)
    share_removed_by_step: np.ndarray


def transient_analysis(holds: list[Hold], kind: str, tw_s: float = DEFAULT_TW_S,
                       tws: np.ndarray | None = None) -> TransientResult:
    """Average the std curves of every step (same step index across trials)."""
    if tws is None:
        shortest = min(float(h.since_s[-1]) for h in holds) if holds else 3.0
        tws = np.round(np.arange(0.0, max(shortest - 0.2, tw_s) + 1e-9, 0.05), 6)
    if not np.any(np.isclose(tws, tw_s)):
        tws = np.sort(np.append(tws, tw_s))
    by_step: dict[int, list[Hold]] = {}
    for h in holds:
        by_step.setdefault(h.step, []).append(h)
    steps = sorted(by_step)
    curves = np.array([np.nanmean([std_curve(h, tws) for h in by_step[s]], axis=0)
                       for s in steps]).reshape(len(steps), len(tws))
    levels = [float(np.median([h.level for h in by_step[s]])) for s in steps]
    i_tw = int(np.argmin(np.abs(tws - tw_s)))
    with np.errstate(invalid="ignore", divide="ignore"):
        # a step whose F_h does not vary at all (a level short of the hand) has no share
        shares = np.where(curves[:, 0] > MIN_STEP_STD_N, 1.0 - curves[:, i_tw] / curves[:, 0],
                          np.nan)
        mean_curve = np.nanmean(curves, axis=0) if len(steps) else np.full(len(tws), np.nan)
    share = float(np.nanmean(shares)) if np.isfinite(shares).any() else float("nan")
    return TransientResult(kind, tws, steps, levels, curves, mean_curve, tw_s, share, shares)


@dataclass
class StepMeans:
    """Mean F_h after TW per (participant, step), and the average over participants (4.4)."""

    kind: str
    rows: list[dict]  # participant, step, level, q0, mean_force_n, n_trials
    average: list[dict]  # step, level, mean_force_n, sd_force_n, n_participants


def step_means(holds: list[Hold], kind: str, tw_s: float = DEFAULT_TW_S) -> StepMeans:
    """Each participant's mean F_h per step (over repeats), then the participants' average."""
    cells: dict[tuple[str, int], list[Hold]] = {}
    for h in holds:
        cells.setdefault((h.trial.participant, h.step), []).append(h)
    rows: list[dict[str, Any]] = []
    for (participant, step), hs in sorted(cells.items()):
        means = [float(np.mean(r)) for r in (h.after(tw_s) for h in hs) if len(r)]
        if not means:
            continue
        rows.append({"participant": participant, "step": step,
                     "level": float(np.median([h.level for h in hs])),
                     # a session without q0 (or q0 = 0) must not hide another's
                     "q0": next((h.trial.q0 for h in hs if h.trial.q0), None),
                     "mean_force_n": float(np.mean(means)),
                     "n_trials": len(means)})
    average = []
    for step in sorted({r["step"] for r in rows}):
        vals = np.array([r["mean_force_n"] for r in rows if r["step"] == step])
        level = float(np.median([r["level"] for r in rows if r["step"] == step]))
        average.append({"step": step, "level": level, "mean_force_n": float(vals.mean()),
                        "sd_force_n": float(vals.std(ddof=1)) if len(vals) > 1 else float("nan"),
                        "n_participants": len(vals)})
    return StepMeans(kind, rows, average)
