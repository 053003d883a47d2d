"""The order effect a counterbalanced study makes measurable: do the answers, or F_h, depend
on a trial's position in the sequence, and on the controller that came just before it?

For each outcome (every question, and the mean F_h in contact of the trial) a linear mixed
model from statsmodels (``mixedlm``, a random intercept per participant) is fitted to the
user-study trials that have a predecessor:

    y ~ C(controller) + position + C(previous)

``position`` is the trial's 1-based place among the user-study trials (a linear trend),
``previous`` the controller of the trial just before it (first-order carry-over). Each term
is tested with a Wald test (``wald_test_terms``). The controller term is in the model so
that the order terms are judged against it; it is the chapter-6 comparison, reported there.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

FORCE = "F_h"


@dataclass(frozen=True)
class OrderRow:
    """One user-study trial with its place in the sequence."""

    participant: str
    trial: int
    position: int
    controller: str
    previous: str | None
    outcomes: dict[str, float]


def trial_rows(schedules: dict[str, list[tuple[int, str]]],
               answers: dict[tuple[str, int], dict[str, float]],
               force: dict[tuple[str, int], float]) -> list[OrderRow]:
    """Rows from each participant's user-study (trial index, controller) sequence, the
    answers by (participant, trial) and the mean F_h by (participant, trial)."""
    rows = []
    for p, seq in schedules.items():
        prev: str | None = None
        for pos, (index, controller) in enumerate(seq, start=1):
            y = dict(answers.get((p, index), {}))
            if (p, index) in force and np.isfinite(force[(p, index)]):
                y[FORCE] = float(force[(p, index)])
            rows.append(OrderRow(p, index, pos, controller, prev, y))
            prev = controller
    return rows


def frame(rows: list[OrderRow]) -> pd.DataFrame:
    """The long table the models use: one row per trial, one column per outcome."""
    return pd.DataFrame([{"participant": r.participant, "trial": r.trial,
                          "position": r.position, "controller": r.controller,
                          "previous": r.previous, **r.outcomes} for r in rows])


def fit(df: pd.DataFrame, outcome: str) -> dict:
    """The mixed model for one outcome: per term chi², df and p, the position slope."""
    import statsmodels.formula.api as smf

    d = df[df["previous"].notna() & df[outcome].notna()] if outcome in df else df.iloc[:0]
    base: dict[str, Any] = {"outcome": outcome, "n_trials": int(len(d)),
            "n_participants": int(d["participant"].nunique()) if len(d) else 0,
            "model": "mixedlm: y ~ C(controller) + position + C(previous), "
                     "random intercept per participant"}
    if base["n_participants"] < 2 or len(d) < 8:
        return {**base, "note": "not estimable: needs at least 2 participants and 8 trials "
                "with a predecessor"}
    if d[outcome].nunique() < 2:
        return {**base, "note": "not estimable: the outcome never varies"}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            model = smf.mixedlm(f"Q('{outcome}') ~ C(controller) + position + C(previous)", d,
                                groups=d["participant"])
            res = model.fit(reml=True)
            terms = res.wald_test_terms(scalar=True).table
        except (ValueError, np.linalg.LinAlgError) as exc:
            return {**base, "note": f"not estimable: {exc}"}
    if len(d) - len(res.fe_params) < 2 or not res.scale > 1e-6 * float(d[outcome].var()):
        # the fixed effects leave (almost) nothing over: Wald statistics would be noise
        return {**base, "note": "not estimable: the model fits these few trials exactly; "
                "more participants are needed"}
    out = {**base}
    for name, key in (("position", "position"), ("C(previous)", "previous"),
                      ("C(controller)", "controller")):
        if name in terms.index:
            row = terms.loc[name]
            out[f"{key}_chi2"] = float(row["statistic"])
            out[f"{key}_df"] = int(row["df_constraint"])
            out[f"{key}_p"] = float(row["pvalue"])
    out["position_slope"] = float(res.params.get("position", np.nan))
    out["position_slope_se"] = float(res.bse.get("position", np.nan))
    notes = sorted({str(w.message).splitlines()[0] for w in caught})
    if not res.converged:
        notes.insert(0, "the fit did not converge")
    if notes:
        out["note"] = "; ".join(notes)[:300]
    return out


def analyse(rows: list[OrderRow], outcomes: list[str]) -> list[dict]:
    """One result per outcome (questions in the protocol's order, then F_h)."""
    df = frame(rows)
    return [fit(df, o) for o in outcomes]


def carry_over_deviation(df: pd.DataFrame, outcome: str) -> pd.Series:
    """Mean of y minus its participant-by-controller mean, by previous controller, in SDs of
    y: what is left for the predecessor once the participant and the current controller are
    removed (in SDs, so answers and F_h share one axis)."""
    d = df[df["previous"].notna() & df[outcome].notna()].copy()
    if d.empty:
        return pd.Series(dtype=float)
    d["dev"] = d[outcome] - d.groupby(["participant", "controller"])[outcome].transform("mean")
    sd = float(d[outcome].std(ddof=1))
    return d.groupby("previous")["dev"].mean() / (sd if sd > 0 else 1.0)


def plot(rows: list[OrderRow], outcomes: list[str], results: list[dict], path: Path,
         pdf: bool = False) -> list[Path]:
    """Answers and F_h by position (mean, 95 % CI over participants), and the carry-over
    deviations by previous controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy import stats

    from orchestrator.analysis.plots import _save

    df = frame(rows)
    questions = [o for o in outcomes if o != FORCE and o in df]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.3))
    ax, axf, axc = axes
    p_of = {r["outcome"]: r.get("position_p") for r in results}
    prev_p = {r["outcome"]: r.get("previous_p") for r in results}
    for q in questions:
        g = df.groupby("position")[q]
        ax.plot(g.mean().index, g.mean().values, "o-", ms=3, lw=1,
                label=f"{q} (position p = {_p(p_of.get(q))})")
    ax.set_xlabel("position of the trial in the sequence")
    ax.set_ylabel("mean answer")
    ax.set_title("answers by position")
    ax.set_xticks(sorted(df["position"].unique()))
    ax.legend(fontsize=7)
    if FORCE in df:
        g = df.groupby("position")[FORCE]
        m, s, n = g.mean(), g.std(ddof=1), g.count()
        half = [stats.t.ppf(0.975, k - 1) * sd / np.sqrt(k) if k > 1 else np.nan
                for sd, k in zip(s.values, n.values, strict=True)]
        axf.errorbar(m.index, m.values, yerr=np.nan_to_num(half), fmt="o-", ms=3, capsize=3,
                     color="tab:blue", label=f"position p = {_p(p_of.get(FORCE))}")
        axf.legend(fontsize=8)
        axf.set_xticks(sorted(df["position"].unique()))
    axf.set_xlabel("position of the trial in the sequence")
    axf.set_ylabel("mean $F_h$ in contact (N), 95 % CI")
    axf.set_title("$F_h$ by position")
    names = sorted(df["controller"].unique())
    width = 0.8 / max(1, len(questions) + (FORCE in df))
    for i, o in enumerate([*questions, *([FORCE] if FORCE in df else [])]):
        dev = carry_over_deviation(df, o).reindex(names)
        axc.bar(np.arange(len(names)) + i * width, dev.values, width,
                label=f"{o} (previous p = {_p(prev_p.get(o))})")
    axc.axhline(0, color="black", lw=0.8)
    axc.set_xticks(np.arange(len(names)) + width * (len(questions)) / 2, names)
    axc.set_xlabel("controller of the previous trial")
    axc.set_ylabel("deviation from the participant's mean for\nthe current controller (SDs)")
    axc.set_title("carry-over")
    axc.legend(fontsize=6)
    fig.suptitle("Order effect: linear mixed model per outcome, random intercept per "
                 "participant (Wald tests)", fontsize=10)
    return _save(fig, path, pdf)


def _p(p: float | None) -> str:
    return "n/a" if p is None or not np.isfinite(p) else f"{p:.3g}"
