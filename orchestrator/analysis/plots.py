"""Figures (matplotlib, Agg): thesis Fig. 4.2, 4.5, 4.7, 4.8, 6.3 and a handshake summary.

Each function draws one figure, saves it as PNG (and PDF when asked) and returns the paths.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import FuncFormatter, MaxNLocator  # noqa: E402

from hardware.fsr.model import OriginCubic  # noqa: E402
from orchestrator.analysis.errors import natural_key  # noqa: E402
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


def step_average_figure(means: StepMeans) -> plt.Figure:
    """Fig. 4.7 as a Figure: steps are categories (integers), so nothing joins them."""
    fig, ax = plt.subplots(figsize=(9, 4.5))
    participants = sorted({r["participant"] for r in means.rows}, key=natural_key)
    cmap = plt.get_cmap("tab10")
    for i, p in enumerate(participants):
        rows = [r for r in means.rows if r["participant"] == p]
        ax.plot([r["step"] + 1 for r in rows], [r["mean_force_n"] for r in rows], "o",
                ls="none", ms=3, color=cmap(i % 10), alpha=0.8, label=f"participant {p}")
    steps = [a["step"] + 1 for a in means.average]
    sd = [a["sd_force_n"] for a in means.average]
    ax.errorbar(steps, [a["mean_force_n"] for a in means.average],
                yerr=[v if np.isfinite(v) else np.nan for v in sd], fmt="s", ls="none",
                color="black", ms=5, capsize=3,
                label="mean over participants (± SD; n per step in the table)")
    ax2 = ax.twinx()
    ax2.plot(steps, [a["level"] for a in means.average], "_", ls="none", ms=12,
             color="tab:orange", alpha=0.8, label="$q_{ref}$ of the step")
    ax2.set_ylabel("$q_{ref}$ (ticks)")
    ax.set_xlabel("step (hold number, in order)")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("mean $F_h$ after TW (N)")
    single = not any(np.isfinite(v) for v in sd)
    ax.set_title(f"{means.kind}: participant average per step (4.4)"
                 + ("\none participant: SD not estimable" if single else ""))
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, ncol=min(6, len(h1 + h2)), loc="upper center",
              bbox_to_anchor=(0.5, -0.14))
    return fig


def step_average(means: StepMeans, path: Path, pdf: bool = False) -> list[Path]:
    """Fig. 4.7: each participant's mean F_h per step, and the average over participants."""
    return _save(step_average_figure(means), path, pdf)


def cubic_fit(fit: CubicFit, path: Path, *, xlabel: str, ylabel: str, title: str,
              reference: OriginCubic | None = None, reference_label: str = "thesis",
              pdf: bool = False,
              left_out: tuple[np.ndarray, np.ndarray] | None = None) -> list[Path]:
    """Fig. 4.8 (and the FSR calibration plot): data, fitted cubic, residuals below;
    ``left_out`` (x, y) are samples not fitted (saturated sensors), drawn in grey."""
    fig, (ax, axr) = plt.subplots(2, 1, figsize=(7, 6), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    if left_out is not None:
        ax.plot(*left_out, ".", ms=3, alpha=0.3, color="tab:gray",
                label=f"saturated, not fitted ({len(left_out[0])})")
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


def _ci95(values: np.ndarray) -> float:
    """Half width of the t-based 95 % CI of the mean; NaN (not estimable) below n = 2."""
    from scipy import stats

    n = len(values)
    if n < 2:
        return float("nan")
    return float(stats.t.ppf(0.975, n - 1) * values.std(ddof=1) / np.sqrt(n))


def _not_estimable(ax: plt.Axes, x: float, y: float) -> None:
    ax.annotate("n = 1:\nCI not\nestimable", (x, y), xytext=(0, 4), textcoords="offset points",
                ha="center", va="bottom", fontsize=7, color="dimgray")


def _stretches(items: list[TrialHandshakes]) -> list[tuple[np.ndarray, str, str]]:
    """Every stretch the rules looked at, by what became of it: (durations, what, colour)."""
    def joined(get) -> np.ndarray:
        parts = [d for d in map(get, items) if d is not None]
        return np.concatenate(parts) if parts else np.empty(0)

    return [(joined(lambda h: h.durations_s), "counted handshakes", "tab:green"),
            (joined(lambda h: h.dropped_durations_s), "dropped: shorter than the minimum",
             "tab:gray"),
            (joined(lambda h: h.uncounted_durations_s), "not counted: ran to the file's end",
             "tab:orange")]


def _duration_histogram(axd: plt.Axes, items: list[TrialHandshakes],
                        min_handshake_s: float) -> None:
    """Every stretch (after merging), stacked by what the rules made of it, and the minimum
    marked, so the fragments the minimum removed stay in view."""
    groups = [(d[d > 0], what, colour) for d, what, colour in _stretches(items)]
    groups = [g for g in groups if len(g[0])]
    every = np.concatenate([d for d, _, _ in groups]) if groups else np.empty(0)
    if len(every):
        lo, hi = float(every.min()), float(every.max())
        if min_handshake_s > 0:  # the minimum inside the axis, whatever the data
            lo, hi = min(lo, min_handshake_s / 1.5), max(hi, min_handshake_s * 1.5)
        bins = np.geomspace(lo, hi * 1.0001, 40).tolist()
        axd.hist([d for d, _, _ in groups], bins=bins, stacked=True, alpha=0.8,
                 color=[c for _, _, c in groups],
                 label=[f"{what} ({len(d)})" for d, what, _ in groups])
        axd.set_xscale("log")
        plain = FuncFormatter(lambda v, _: f"{v:g}")  # 0.01, 0.1, 2 rather than 2x10^0
        axd.xaxis.set_major_formatter(plain)
        keep = "23456789" if hi < 5 * lo else "25"  # label more on a narrow range
        axd.xaxis.set_minor_formatter(FuncFormatter(
            lambda v, _: f"{v:.2g}" if f"{v:.1e}"[0] in keep else ""))
    if min_handshake_s > 0:
        axd.axvline(min_handshake_s, color="black", ls="--", lw=1.2,
                    label=f"minimum handshake {min_handshake_s:g} s")
    if len(every):
        axd.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2)
    counted = groups[0][0] if groups and groups[0][1] == "counted handshakes" else np.empty(0)
    axd.set_xlabel("stretch of contact (s, log axis)")
    axd.set_ylabel("stretches")
    axd.set_title(f"durations of every stretch of contact ({len(every)})\n{len(counted)} "
                  "counted as handshakes" + (f", mean {counted.mean():.2f} s" if len(counted)
                                             else ""), fontsize=10)


def handshake_figure(items: list[TrialHandshakes], min_handshake_s: float = 0.0) -> plt.Figure:
    """Mean F_h per controller (participant means, 95 % CI) and the histogram of every
    stretch's duration with the minimum handshake (``min_handshake_s``) marked."""
    by = participant_force(items)
    controllers = sorted(by, key=natural_key)
    fig, (ax, axd) = plt.subplots(1, 2, figsize=(10, 4.6))
    means = [float(np.mean(list(by[c].values()))) for c in controllers]
    errs = [_ci95(np.array(list(by[c].values()))) for c in controllers]
    x = np.arange(len(controllers))
    ax.bar(x, means, color="tab:blue", alpha=0.8)
    ax.errorbar(x, means, yerr=errs, fmt="none", ecolor="black", capsize=4)
    ax.set_xticks(x, [f"{c}\nn = {len(by[c])}" for c in controllers])
    for i, e in enumerate(errs):
        if not np.isfinite(e):
            _not_estimable(ax, i, means[i])
    top = max((m + (e if np.isfinite(e) else 0) for m, e in zip(means, errs, strict=True)),
              default=1.0)
    ax.set_ylim(0, top * 1.25 if top > 0 else 1.0)  # room for the notes, under the title
    ax.set_xlabel("controller (n = participants)")
    ax.set_ylabel("mean $F_h$ in contact (N)")
    ax.set_title("human force by controller\nmean of the participants' means, 95 % CI",
                 fontsize=10)
    _duration_histogram(axd, items, min_handshake_s)
    return fig


def handshake_summary(items: list[TrialHandshakes], path: Path, pdf: bool = False,
                      min_handshake_s: float = 0.0) -> list[Path]:
    """Mean F_h per controller (participant means, 95 % CI) and the duration histogram."""
    return _save(handshake_figure(items, min_handshake_s), path, pdf)


def bracket_levels(spans: list[tuple[int, int]]) -> list[int]:
    """A level (0, 1, ...) for each bracket so that brackets on one level never overlap
    (touching ends count as overlap, so their stars never meet); greedy, shortest first."""
    order = sorted(range(len(spans)), key=lambda k: (abs(spans[k][1] - spans[k][0]),
                                                     min(spans[k])))
    taken: list[list[tuple[int, int]]] = []
    out = [0] * len(spans)
    for k in order:
        lo, hi = sorted(spans[k])
        level = next((i for i, used in enumerate(taken)
                      if all(hi < a or lo > b for a, b in used)), len(taken))
        if level == len(taken):
            taken.append([])
        taken[level].append((lo, hi))
        out[k] = level
    return out


def questionnaire_figure(result: dict) -> plt.Figure:
    """Fig. 6.3 as a Figure: M and 95 % CI as points on the scale's own range (a Likert
    answer has no zero), brackets stacked above the data, inside the axes."""
    scale = int(result.get("scale") or 7)
    questions = sorted({d["question"] for d in result["descriptive"]}, key=natural_key)
    fig, axes = plt.subplots(1, len(questions), figsize=(max(6.0, 3.2 * len(questions)), 4.8),
                             sharey=True, squeeze=False)
    step = 0.07 * (scale - 1)
    tops = []
    for ax, q in zip(axes[0], questions, strict=True):
        rows = [d for d in result["descriptive"] if d["question"] == q]
        names = [d["controller"] for d in rows]
        x = np.arange(len(rows))
        colours = plt.get_cmap("tab10")(np.arange(len(rows)) % 10)
        half = [d["ci95_half_width"] if d["ci95_half_width"] is not None else np.nan
                for d in rows]
        for i, d in enumerate(rows):
            ax.errorbar([i], [d["M"]], yerr=[half[i]] if np.isfinite(half[i]) else None,
                        fmt="o", ms=6, color=colours[i], capsize=4)
            if not np.isfinite(half[i]):
                _not_estimable(ax, i, d["M"])
        varies = len({d["n"] for d in result["descriptive"]}) > 1
        ax.set_xticks(x, [f"{c}\nn = {d['n']}" if varies else c
                          for c, d in zip(names, rows, strict=True)])
        ax.set_xlim(-0.6, len(rows) - 0.4)
        ax.set_title(q)
        ax.set_xlabel("controller")
        base = max([scale, *(d["M"] + (h if np.isfinite(h) else 0.6)
                             for d, h in zip(rows, half, strict=True))]) + step
        sig = [t for t in result["tests"] if t["question"] == q and stars(t["p_bonferroni"])]
        spans = [(names.index(t["a"]), names.index(t["b"])) for t in sig]
        levels = bracket_levels(spans)
        for t, (i, j), lv in zip(sig, spans, levels, strict=True):
            y = base + lv * 2 * step
            ax.plot([i, i, j, j], [y, y + step * 0.4, y + step * 0.4, y], color="black", lw=1)
            ax.text((i + j) / 2, y + step * 0.45, stars(t["p_bonferroni"]), ha="center",
                    va="bottom", fontsize=9)
        tops.append(base + (max(levels) + 1) * 2 * step if levels else scale + 0.5)
    axes[0][0].set_ylim(0.5, max(tops))
    axes[0][0].set_yticks(range(1, scale + 1))
    axes[0][0].set_ylabel(f"answer (1-{scale}), M and 95 % CI")
    n = max((d["n"] for d in result["descriptive"]), default=0)
    phase = f", phase {result['phase']}" if result.get("phase") else ""
    fig.suptitle(f"Questionnaire{phase} by controller: M and 95 % CI over {n} participants\n"
                 "(means of participant means); brackets: paired t-tests, "
                 "Bonferroni-corrected", fontsize=9)
    return fig


def questionnaire_bars(result: dict, path: Path, pdf: bool = False) -> list[Path]:
    """Fig. 6.3: one panel per question, M with 95 % CI per controller, Bonferroni-corrected
    significance brackets (* p < .05, ** p < .01, *** p < .001)."""
    return _save(questionnaire_figure(result), path, pdf)
