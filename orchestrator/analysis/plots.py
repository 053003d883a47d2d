"""Figures (matplotlib, Agg): thesis Fig. 4.2, 4.5, 4.7, 4.8, 6.3 and a handshake summary.

Each function draws one figure, saves it as PNG (and PDF when asked) and returns the paths.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hardware.fsr.model import OriginCubic  # noqa: E402
from orchestrator.analysis.fits import CubicFit  # noqa: E402
from orchestrator.analysis.handshakes import TrialHandshakes  # noqa: E402
from orchestrator.analysis.stats import participant_force, stars  # noqa: E402
from orchestrator.analysis.transient import Hold, StepMeans, TransientResult  # noqa: E402


def _save(fig: plt.Figure, path: Path, pdf: bool) -> list[Path]:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    out = [path.with_suffix(".png")]
    fig.savefig(out[0], dpi=120)
    if pdf:
        out.append(path.with_suffix(".pdf"))
        fig.savefig(out[1])
    plt.close(fig)
    return out


def trial_trace(holds: list[Hold], tw_s: float, path: Path, pdf: bool = False) -> list[Path]:
    """Fig. 4.2: q_ref and F_h of one trial over time, the dropped transients shaded."""
    trial = holds[0].trial
    t = trial.t if trial.t is not None else np.arange(len(trial.F_h)) / trial.rate_hz
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(t, trial.F_h, color="tab:blue", lw=1.0, label="$F_h$")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("human force $F_h$ (N)")
    ax2 = ax.twinx()
    if trial.q_ref is not None:  # a legacy file without q_ref still shows its force
        ax2.plot(t, trial.q_ref, color="tab:orange", lw=1.2, label="$q_{ref}$")
    ax2.set_ylabel("closure reference $q_{ref}$ (ticks)")
    for i, h in enumerate(holds):
        ax.axvspan(h.start_s, h.start_s + tw_s, color="grey", alpha=0.25, lw=0,
                   label=f"dropped transient (TW = {tw_s:g} s)" if i == 0 else None)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=3,
              fontsize=8)
    ax.set_title(f"{trial.kind} trial, participant {trial.participant} ({trial.path.name})")
    return _save(fig, path, pdf)


def std_vs_tw(result: TransientResult, path: Path, pdf: bool = False) -> list[Path]:
    """Fig. 4.5: std of F_h over the hold after TW, per step (thin) and averaged (thick)."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, curve in enumerate(result.curves):
        ax.plot(result.tws, curve, color="tab:blue", alpha=0.25, lw=0.8,
                label="each step" if i == 0 else None)
    ax.plot(result.tws, result.mean_curve, color="black", lw=2.2, label="mean over steps")
    ax.axvline(result.tw_s, color="tab:red", ls="--",
               label=f"TW = {result.tw_s:g} s: {100 * result.share_removed:.1f} % of std removed")
    ax.set_xlabel("transient window TW (s)")
    ax.set_ylabel("std of $F_h$ after TW (N)")
    ax.set_title(f"{result.kind}: std of $F_h$ vs transient window ({len(result.steps)} steps)")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    return _save(fig, path, pdf)


def step_average(means: StepMeans, path: Path, pdf: bool = False) -> list[Path]:
    """Fig. 4.7: each participant's mean F_h per step, and the average over participants."""
    fig, ax = plt.subplots(figsize=(9, 4.5))
    participants = sorted({r["participant"] for r in means.rows})
    cmap = plt.get_cmap("tab10")
    for i, p in enumerate(participants):
        rows = [r for r in means.rows if r["participant"] == p]
        ax.plot([r["step"] + 1 for r in rows], [r["mean_force_n"] for r in rows], "o",
                ms=3, color=cmap(i % 10), alpha=0.8, label=f"participant {p}")
    steps = [a["step"] + 1 for a in means.average]
    ax.errorbar(steps, [a["mean_force_n"] for a in means.average],
                yerr=[0 if not np.isfinite(a["sd_force_n"]) else a["sd_force_n"]
                      for a in means.average],
                color="black", lw=1.8, capsize=3, label="mean over participants (± SD)")
    ax2 = ax.twinx()
    ax2.step(steps, [a["level"] for a in means.average], where="mid", color="tab:orange",
             alpha=0.6, label="$q_{ref}$ of the step")
    ax2.set_ylabel("$q_{ref}$ (ticks)")
    ax.set_xlabel("step")
    ax.set_ylabel("mean $F_h$ after TW (N)")
    ax.set_title(f"{means.kind}: participant average per step (4.4)")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, ncol=min(6, len(h1 + h2)), loc="upper center",
              bbox_to_anchor=(0.5, -0.14))
    return _save(fig, path, pdf)


def cubic_fit(fit: CubicFit, path: Path, *, xlabel: str, ylabel: str, title: str,
              reference: OriginCubic | None = None, reference_label: str = "thesis",
              pdf: bool = False) -> list[Path]:
    """Fig. 4.8 (and the FSR calibration plot): data, fitted cubic, residuals below."""
    fig, (ax, axr) = plt.subplots(2, 1, figsize=(7, 6), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(fit.x, fit.y, ".", ms=4, alpha=0.5, color="tab:blue", label="data")
    grid = np.linspace(0, float(np.max(fit.x)) if len(fit.x) else 1.0, 200)
    c = fit.cubic
    ax.plot(grid, [c(v) for v in grid], color="black", lw=2,
            label=f"fit: {c.a3:.3g}x³ {c.a2:+.3g}x² {c.a1:+.3g}x  (R² = {fit.r2:.3f})")
    if reference is not None:
        ax.plot(grid, [reference(v) for v in grid], "--", color="tab:red", lw=1.2,
                label=reference_label)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    axr.axhline(0, color="black", lw=0.8)
    axr.plot(fit.x, fit.residuals, ".", ms=3, color="tab:blue")
    axr.set_xlabel(xlabel)
    axr.set_ylabel(f"residual\n(RMSE {fit.rmse:.3g})")
    return _save(fig, path, pdf)


def handshake_summary(items: list[TrialHandshakes], path: Path,
                      pdf: bool = False) -> list[Path]:
    """Mean F_h per controller (participant means, 95 % CI) and the duration histogram."""
    from scipy import stats

    by = participant_force(items)
    controllers = sorted(by)
    fig, (ax, axd) = plt.subplots(1, 2, figsize=(10, 4))
    means, errs = [], []
    for c in controllers:
        v = np.array(list(by[c].values()))
        means.append(v.mean())
        errs.append(stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v))
                    if len(v) > 1 else 0.0)
    ax.bar(controllers, means, yerr=errs, capsize=4, color="tab:blue", alpha=0.8,
           label="mean of participant means (95 % CI)")
    ax.set_xlabel("controller")
    ax.set_ylabel("mean $F_h$ in contact (N)")
    ax.set_title("human force by controller")
    ax.legend(fontsize=8)
    durations = np.concatenate([h.durations_s for h in items]) if items else np.empty(0)
    axd.hist(durations, bins=30, color="tab:green", alpha=0.8,
             label=f"{len(durations)} handshakes, mean {durations.mean():.2f} s"
             if len(durations) else "no handshakes")
    axd.set_xlabel("handshake duration (s)")
    axd.set_ylabel("handshakes")
    axd.set_title("handshake durations")
    axd.legend(fontsize=8)
    return _save(fig, path, pdf)


def questionnaire_bars(result: dict, path: Path, pdf: bool = False) -> list[Path]:
    """Fig. 6.3: one panel per question, M with 95 % CI per controller, Bonferroni-corrected
    significance brackets (* p < .05, ** p < .01, *** p < .001)."""
    questions = sorted({d["question"] for d in result["descriptive"]},
                       key=lambda q: int(q[1:]) if q[1:].isdigit() else 0)
    fig, axes = plt.subplots(1, len(questions), figsize=(3.2 * len(questions), 4.2),
                             sharey=True, squeeze=False)
    for ax, q in zip(axes[0], questions, strict=True):
        rows = [d for d in result["descriptive"] if d["question"] == q]
        names = [d["controller"] for d in rows]
        x = np.arange(len(rows))
        ax.bar(x, [d["M"] for d in rows], yerr=[np.nan_to_num(d["ci95_half_width"]) for d in rows],
               capsize=4, color=plt.get_cmap("tab10")(np.arange(len(rows)) % 10), alpha=0.85)
        ax.set_xticks(x, names)
        ax.set_title(q)
        ax.set_xlabel("controller")
        top = max((d["M"] + np.nan_to_num(d["ci95_half_width"]) for d in rows), default=7)
        level = max(top, 1) + 0.3
        for t in result["tests"]:
            if t["question"] != q or not stars(t["p_bonferroni"]):
                continue
            i, j = names.index(t["a"]), names.index(t["b"])
            ax.plot([i, i, j, j], [level, level + 0.15, level + 0.15, level], color="black",
                    lw=1)
            ax.text((i + j) / 2, level + 0.17, stars(t["p_bonferroni"]), ha="center",
                    va="bottom")
            level += 0.6
        ax.set_ylim(0, max(8.0, level + 0.3))
    axes[0][0].set_ylabel("mean answer (1-7 Likert), 95 % CI")
    n = max((d["n"] for d in result["descriptive"]), default=0)
    fig.suptitle(f"Questionnaire by controller: M and 95 % CI over {n} participants; "
                 "brackets: paired t-tests, Bonferroni-corrected", fontsize=10)
    return _save(fig, path, pdf)
