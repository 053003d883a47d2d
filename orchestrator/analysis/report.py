"""Run every analysis on a Dataset, and write the report, tables and figures."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hardware.fsr.model import THESIS_FORCE_MAP
from orchestrator.analysis import fits, handshakes, sections, stats, transient
from orchestrator.analysis.dataset import Dataset

HANDSHAKE_KINDS = ("user_study",)
STEP_KINDS = ("step", "pseudorandom")


@dataclass
class Results:
    """What ``analyze`` computed: a JSON-ready summary, tables (name -> rows) and the
    objects the figures need."""

    summary: dict
    tables: dict[str, list[dict]]
    handshakes: list[handshakes.TrialHandshakes] = field(default_factory=list)
    holds: dict[str, list[transient.Hold]] = field(default_factory=dict)
    transients: dict[str, transient.TransientResult] = field(default_factory=dict)
    step_means: dict[str, transient.StepMeans] = field(default_factory=dict)
    force_map: fits.CubicFit | None = None
    questionnaire: dict | None = None


def _clean(value):
    """JSON-safe: NaN/inf -> None, numpy scalars -> Python."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def analyse(data: Dataset, tw_s: float = transient.DEFAULT_TW_S,
            compare: list[tuple[str, str]] | None = None) -> Results:
    """Handshakes, transient filter, force map, force between controllers, questionnaire,
    preferred delays — whatever the data holds."""
    tables: dict[str, list[dict]] = {}
    summary: dict = {"source": data.source, "trials": len(data.trials), "tw_s": tw_s}

    hs = [handshakes.segment(t) for t in data.trials
          if t.kind in HANDSHAKE_KINDS or (t.kind == "" and t.controller)]
    summary["handshakes"] = {**handshakes.summarise(hs),
                             "by_controller": handshakes.grouped(hs, "controller"),
                             "by_participant": handshakes.grouped(hs, "participant")}
    tables["handshakes_by_trial"] = [
        {"file": str(h.trial.path), "participant": h.trial.participant,
         "controller": h.trial.controller, "trial": h.trial.index,
         **handshakes.summarise([h])} for h in hs
    ]
    tables["handshakes_by_controller"] = [
        {"controller": k, **v} for k, v in summary["handshakes"]["by_controller"].items()]
    tables["handshakes_by_participant"] = [
        {"participant": k, **v} for k, v in summary["handshakes"]["by_participant"].items()]
    tables["handshakes"] = [
        {"participant": h.trial.participant, "controller": h.trial.controller,
         "trial": h.trial.index, "handshake": i + 1, "duration_s": float(d),
         "mean_force_n": float(f)}
        for h in hs for i, (d, f) in enumerate(zip(h.durations_s, h.mean_force_n, strict=True))
    ]

    controllers = set(summary["handshakes"]["by_controller"])
    # C2 vs C3 (the thesis's comparison) whenever both exist, plus any pair asked for
    pairs = [("C2", "C3")] if {"C2", "C3"} <= controllers else []
    pairs += [p for p in (compare or []) if p not in pairs]
    comparisons = [stats.compare_force(hs, a, b) for a, b in pairs]
    summary["force_comparison"] = comparisons
    tables["force_comparison"] = comparisons

    res = Results(summary, tables, handshakes=hs)
    for kind in STEP_KINDS:
        holds = [h for t in data.trials if t.kind == kind for h in transient.find_holds(t)]
        if not holds:
            continue
        tr = transient.transient_analysis(holds, kind, tw_s)
        sm = transient.step_means(holds, kind, tw_s)
        res.holds[kind], res.transients[kind], res.step_means[kind] = holds, tr, sm
        summary.setdefault("transient", {})[kind] = {
            "steps": len(tr.steps), "holds": len(holds), "tw_s": tw_s,
            "share_removed": tr.share_removed,
            "share_removed_of_mean_curve": float(1 - tr.mean_curve[
                int(np.argmin(np.abs(tr.tws - tw_s)))] / tr.mean_curve[0]),
        }
        tables[f"std_vs_tw_{kind}"] = [
            {"step": "mean" if s is None else s + 1,
             "level": "" if s is None else tr.levels[i], "tw_s": float(tw), "std_n": float(v)}
            for i, (s, curve) in enumerate([*zip(tr.steps, tr.curves, strict=True),
                                            (None, tr.mean_curve)])
            for tw, v in zip(tr.tws, curve, strict=True)
        ]
        tables[f"step_means_{kind}"] = [{**r, "step": r["step"] + 1} for r in sm.rows]
        tables[f"step_average_{kind}"] = [{**a, "step": a["step"] + 1} for a in sm.average]
    if res.step_means:
        x, y = fits.force_map_points(list(res.step_means.values()))
        if len(x) >= 3:
            fit = fits.fit_origin_cubic(x, y)
            res.force_map = fit
            summary["force_map"] = {"cubic": fit.coefficients, "r2": fit.r2, "rmse": fit.rmse,
                                    "points": len(x), "x": "F_h (N)", "y": "q_ref - q0 (ticks)"}
            tables["force_map_points"] = [
                {"F_h_n": float(a), "q_ref_minus_q0": float(b), "residual": float(r)}
                for a, b, r in zip(fit.x, fit.y, fit.residuals, strict=True)]

    if data.responses:
        q = stats.questionnaire(data.responses)
        res.questionnaire = q
        summary["questionnaire"] = {"descriptive": q["descriptive"], "tests": q["tests"]}
        tables["questionnaire_participant_means"] = [
            {"question": qq, "controller": c, "participant": p, "mean": v}
            for qq, by_c in q["means"].items() for c, by_p in by_c.items()
            for p, v in by_p.items()]
        tables["questionnaire_descriptive"] = q["descriptive"]
        tables["questionnaire_tests"] = [{**t, "stars": stats.stars(t["p_bonferroni"])}
                                         for t in q["tests"]]
    delays = stats.preferred_delays(data.sessions)
    if delays["n"]:
        summary["delay_preference"] = delays
        tables["preferred_delay"] = [{"participant": p, **v}
                                     for p, v in delays["by_participant"].items()]
    sections.add_kind_sections(data.trials, summary, tables)
    res.summary = _clean(summary)
    return res


def write_tables(tables: dict[str, list[dict]], out: Path) -> list[Path]:
    """Each table as ``tables/<name>.csv``, and all of them in ``tables/tables.json``."""
    folder = out / "tables"
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, rows in tables.items():
        path = folder / f"{name}.csv"
        columns = list(dict.fromkeys(k for r in rows for k in r)) or ["empty"]
        with path.open("w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, columns)
            w.writeheader()
            w.writerows(_clean(rows))
        written.append(path)
    path = folder / "tables.json"
    path.write_text(json.dumps(_clean(tables), indent=1), encoding="utf-8")
    return [*written, path]


def write_figures(res: Results, out: Path, pdf: bool = False) -> dict[str, Path]:
    """Every figure the data allows; name -> PNG path."""
    from orchestrator.analysis import plots

    figs: dict[str, Path] = {}
    folder = out / "figures"
    if res.handshakes and any(h.count for h in res.handshakes):
        figs["Handshakes by controller"] = plots.handshake_summary(
            res.handshakes, folder / "handshakes", pdf)[0]
    tw = res.summary["tw_s"]
    for kind, holds in res.holds.items():
        first = holds[0].trial
        figs[f"{kind}: one trial (Fig. 4.2)"] = plots.trial_trace(
            [h for h in holds if h.trial is first], tw, folder / f"trace_{kind}", pdf)[0]
        figs[f"{kind}: std of F_h vs TW (Fig. 4.5)"] = plots.std_vs_tw(
            res.transients[kind], folder / f"std_vs_tw_{kind}", pdf)[0]
        figs[f"{kind}: participant average per step (Fig. 4.7)"] = plots.step_average(
            res.step_means[kind], folder / f"step_average_{kind}", pdf)[0]
    if res.force_map is not None:
        figs["Force map fit (Fig. 4.8)"] = plots.cubic_fit(
            res.force_map, folder / "force_map", xlabel="force $F_h \\approx F_r$ (N)",
            ylabel="$q_{ref} - q_0$ (ticks)", title="Force map: cubic through the origin (4.5)",
            reference=THESIS_FORCE_MAP, reference_label="thesis (4.6)", pdf=pdf)[0]
    if res.questionnaire is not None:
        figs["Questionnaire (Fig. 6.3)"] = plots.questionnaire_bars(
            res.questionnaire, folder / "questionnaire", pdf)[0]
    return figs


def _fmt(v) -> str:
    if isinstance(v, float):
        if not math.isfinite(v):
            return ""
        return f"{v:.0f}" if v.is_integer() and abs(v) < 1e9 else f"{v:.4g}"
    return "" if v is None else str(v)


def markdown_table(rows: list[dict], columns: list[str] | None = None) -> str:
    """A Markdown table of ``rows``."""
    if not rows:
        return "_none_\n"
    columns = columns or list(dict.fromkeys(k for r in rows for k in r))
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_fmt(r.get(c)) for c in columns) + " |" for r in rows]
    return "\n" + "\n".join(lines) + "\n\n"


def write_report(res: Results, out: Path, figures: dict[str, Path]) -> Path:
    """``report.md``: the summary tables, links to every table and figure."""
    s = res.summary
    h = s["handshakes"]
    parts = ["# Handshake analysis\n\n",
             f"Source format: `{s['source']}`; trials read: {s['trials']}; "
             f"transient window TW = {s['tw_s']:g} s.\n",
             "\n## Handshakes (6.1.1)\n\n",
             f"{h['count']} handshakes in {h['n_trials']} trials "
             f"({_fmt(h['per_trial'])} per trial), mean duration {_fmt(h['mean_duration_s'])} s, "
             f"mean F_h over in-contact samples {_fmt(h['mean_force_n'])} N.\n",
             markdown_table(res.tables["handshakes_by_controller"],
                            ["controller", "count", "n_trials", "per_trial", "mean_duration_s",
                             "mean_force_n"]),
             "\n### By participant\n",
             markdown_table(res.tables["handshakes_by_participant"],
                            ["participant", "count", "n_trials", "mean_duration_s",
                             "mean_force_n"])]
    if s["force_comparison"]:
        parts += ["\n## Force between controllers\n",
                  markdown_table(s["force_comparison"],
                                 ["a", "b", "test", "unit", "n_a", "n_b", "mean_a", "sd_a",
                                  "mean_b", "sd_b", "t", "df", "p", "effect", "effect_size"]),
                  "\nThe thesis used a t-test; here it is paired by participant when every "
                  "participant has both controllers, Welch's otherwise.\n"]
    for kind, info in (s.get("transient") or {}).items():
        parts += [f"\n## {kind} trials: transient filter\n",
                  f"{info['holds']} holds in {info['steps']} steps; at TW = {info['tw_s']:g} s "
                  f"the std of F_h falls by {100 * (info['share_removed'] or 0):.1f} % "
                  "(mean over steps; thesis: 62.9 %).\n\n### Participant average per step (4.4)\n",
                  markdown_table(res.tables[f"step_average_{kind}"])]
    if "force_map" in s:
        fm = s["force_map"]
        parts += ["\n## Force map (4.5)\n",
                  f"`q_ref - q0 = {fm['cubic'][0]:.4g} F^3 {fm['cubic'][1]:+.4g} F^2 "
                  f"{fm['cubic'][2]:+.4g} F`, R² = {_fmt(fm['r2'])}, RMSE {_fmt(fm['rmse'])} "
                  f"ticks, {fm['points']} points (thesis: 0.02, -2.86, 157.2).\n\n"
                  f"```yaml\ncalibration: {{force_map: [{fm['cubic'][0]:.6g}, "
                  f"{fm['cubic'][1]:.6g}, {fm['cubic'][2]:.6g}]}}\n```\n"]
    if "questionnaire" in s:
        q = s["questionnaire"]
        parts += ["\n## Questionnaire (6.1.2)\n",
                  markdown_table(q["descriptive"], ["question", "controller", "n", "M", "SD"]),
                  "\n### Paired t-tests, Bonferroni-corrected\n",
                  markdown_table(res.tables["questionnaire_tests"],
                                 ["question", "a", "b", "n", "t", "df", "p", "p_bonferroni",
                                  "stars", "note"])]
    if "delay_preference" in s:
        d = s["delay_preference"]
        parts += ["\n## Delay preference (4.3.3)\n",
                  f"Mean preferred delay {_fmt(d['mean_s'])} s (SD {_fmt(d['sd_s'])}, "
                  f"n = {d['n']}; thesis: 0.12 s).\n",
                  markdown_table(res.tables["preferred_delay"],
                                 ["participant", "delay_s", "source"])]
    parts += sections.markdown(s, res.tables, markdown_table)
    parts.append("\n## Figures\n")
    parts += [f"- [{name}]({p.relative_to(out)})\n\n  ![{name}]({p.relative_to(out)})\n"
              for name, p in figures.items()]
    parts.append("\n## Tables\n")
    parts += [f"- [{n}](tables/{n}.csv)\n" for n in res.tables]
    parts.append("- [all tables as JSON](tables/tables.json)\n")
    path = out / "report.md"
    path.write_text("".join(parts), encoding="utf-8")
    return path


def json_summary(res: Results) -> dict:
    """The ``--json`` object (the ``handshakes`` key holds count, mean_duration_s,
    mean_force_n and by_controller)."""
    return res.summary
