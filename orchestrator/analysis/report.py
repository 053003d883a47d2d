"""Run every analysis on a Dataset, and write the report, tables and figures."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hardware.fsr.model import THESIS_FORCE_MAP
from orchestrator.analysis import (
    columns,
    fits,
    handshakes,
    likert,
    ordinal,
    provenance,
    readers,
    rules,
    sections,
    stats,
    transient,
)
from orchestrator.analysis.dataset import Dataset
from orchestrator.analysis.report_text import markdown_table, write_report  # noqa: F401
from orchestrator.protocol.registry import or_installed

QUESTIONNAIRE_FIGURE = "Questionnaire (Fig. 6.3)"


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
    questionnaire: dict | None = None  # the first questionnaire phase's (of questionnaires)
    questionnaires: list[dict] = field(default_factory=list)  # one per questionnaire phase


def _part(q: dict, key: str) -> list[dict]:
    return q["ordinal"][key] if key in ("friedman", "wilcoxon") else q[key]


def questionnaires(data: Dataset) -> list[dict]:
    """The questionnaire analysed per phase: each phase's own questions, scale (from the
    sessions' protocol copies) and controllers. A phase without controllers gets per-question
    means only: its answers are not a controller's, so nothing is compared."""
    scales = likert.scales_by_phase(data.sessions)
    out = []
    for phase, answers in stats.questionnaire_phases(data.responses).items():
        q = stats.questionnaire(answers)
        q["ordinal"] = ordinal.questionnaire_ordinal(q["means"])
        only = next(iter(scales.values())) if len(scales) == 1 else likert.DEFAULT_SCALE
        q.update(phase=phase, scale=scales.get(phase, only), answers=len(answers),
                 questions=list(dict.fromkeys(k for r in answers for k in r.answers)),
                 controllers=any(r.controller for r in answers))
        out.append(q)
    return out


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
            compare: list[tuple[str, str]] | None = None,
            rules_: rules.Rules | None = None) -> Results:
    """Handshakes, transient filter, force map, force between controllers, questionnaire,
    preferred delays — whatever the data holds; ``summary["absent"]`` says why a part is not."""
    r = rules_ or rules.Rules()
    if data.source == readers.LEGACY and r.merge_gap_s > 0:
        # the original rig wrote one all-zero row between handshakes, whatever the real gap
        r = dataclasses.replace(r, merge_gap_s=0.0)
    tables: dict[str, list[dict]] = {}
    absent: dict[str, str] = {}
    summary: dict = {"source": data.source, "trials": len(data.trials),
                     "trials_by_experiment": provenance.trials_by_experiment(data),
                     "tw_s": None, "rules": r.as_dict(), "absent": absent}
    tables["sessions"] = provenance.sessions_table(data)
    tables["skipped_sessions"] = provenance.skipped_sessions_table(data)
    summary["sessions"] = tables["sessions"]
    summary["skipped_sessions"] = tables["skipped_sessions"]
    summary["widened"] = list(data.widened)
    if data.inventory is not None:
        tables["read"] = provenance.read_table(data)
        summary["read"] = tables["read"]
        summary["controller_map"] = data.inventory.controller_map
    tables["skipped_files"] = provenance.skipped_files_table(data)
    tables["dropped_rows"] = provenance.dropped_rows_table(data)
    tables["flagged_rows"] = provenance.flagged_rows_table(data)
    tables["flags"] = provenance.flags_table(data)
    summary["skipped_files"] = tables["skipped_files"]
    summary["dropped_rows"] = tables["dropped_rows"]
    summary["flagged_rows"] = tables["flagged_rows"]
    summary["flags"] = tables["flags"]

    kinds = or_installed(data.kinds)  # the kinds the dataset was read with
    handshake_kinds = kinds.kinds("handshakes")  # segmented into handshakes (6.1.1)
    raw = [handshakes.segment(t) for t in data.trials
           if t.kind in handshake_kinds or (t.kind == "" and t.controller)]
    hs = [rules.apply(h, r) for h in raw]
    if not hs:
        absent["handshakes"] = "no user-study trials among the recordings"
    summary["handshakes"] = {**rules.summarise(hs, r),
                             "by_controller": rules.grouped(hs, "controller", r),
                             "by_participant": rules.grouped(hs, "participant", r),
                             "fragments": rules.fragments(hs)}
    if r.recipe == "thesis":
        summary["handshakes"]["thesis_6_1_1"] = rules.THESIS_6_1_1
    tables["handshakes_by_trial"] = [
        {"file": str(h.trial.path), "participant": h.trial.participant,
         "controller": h.trial.controller, "trial": h.trial.index,
         **rules.summarise([h], r)} for h in hs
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
    delay = provenance.delay_test(data, r)
    if delay is not None:
        tables["delay_test"], summary["delay_test"] = delay

    by_controller = summary["handshakes"]["by_controller"]
    # C2 vs C3 (the thesis's comparison) whenever both exist, plus any pair asked for
    pairs = [("C2", "C3")] if {"C2", "C3"} <= set(by_controller) else []
    if hs and not pairs:
        missing = " or ".join(c for c in ("C2", "C3") if c not in by_controller)
        absent["force_comparison"] = (
            f"C2 vs C3, the thesis's comparison of F_h, cannot be made: no {missing} among "
            f"the recordings (controllers: {', '.join(by_controller) or 'none'})")
    pairs += [p for p in (compare or []) if p not in pairs]
    comparisons = [stats.compare_force(hs, a, b, r) for a, b in pairs]
    for c in comparisons:
        c["note"] = stats.force_note(c, data.source == readers.LEGACY)
        c["table_mean_a"], c["table_mean_b"] = (by_controller.get(x, {}).get("mean_force_n")
                                                for x in (c["a"], c["b"]))
    summary["force_comparison"] = comparisons
    tables["force_comparison"] = comparisons

    res = Results(summary, tables, handshakes=hs)
    for kind in kinds.kinds("holds"):  # open-loop holds: transient filter, force map
        holds = [h for t in data.trials if t.kind == kind for h in transient.find_holds(t)]
        if not holds:
            continue
        summary["tw_s"] = tw_s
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
        tables[f"step_means_{kind}"] = [{**r_, "step": r_["step"] + 1} for r_ in sm.rows]
        tables[f"step_average_{kind}"] = [{**a, "step": a["step"] + 1} for a in sm.average]
    if not res.step_means:
        absent["transient"] = "no step or pseudorandom trials among the recordings"
        absent["force_map"] = "no step or pseudorandom trials among the recordings"
    else:
        x, y = fits.force_map_points(list(res.step_means.values()))
        with_q0 = {s.participant for s in data.sessions if _usable_q0(s.manifest.get("q0"))}
        if len(x) >= 3:
            fit = fits.fit_origin_cubic(x, y)
            res.force_map = fit
            summary["force_map"] = {"cubic": fit.coefficients, "r2": fit.r2, "rmse": fit.rmse,
                                    "points": len(x), "x": "F_h (N)", "y": "q_ref - q0 (ticks)"}
            tables["force_map_points"] = [
                {"F_h_n": float(a), "q_ref_minus_q0": float(b), "residual": float(r_)}
                for a, b, r_ in zip(fit.x, fit.y, fit.residuals, strict=True)]
        elif not with_q0:
            absent["force_map"] = ("no session had q0 (run the calibrate_q0 phase, or store "
                                   "it with the participant), so q_ref - q0 is unknown")
        else:
            absent["force_map"] = (f"only {len(x)} step means with q_ref >= q0 and F_h <= "
                                   f"{fits.FIT_MAX_F_H_N:g} N; a cubic needs 3")

    if data.responses:
        res.questionnaires = questionnaires(data)
        res.questionnaire = res.questionnaires[0]
        qs = res.questionnaires

        def rows(key: str) -> list[dict]:
            return [{"phase": q["phase"], **row} for q in qs for row in _part(q, key)]

        scales = {q["scale"] for q in qs}
        summary["questionnaire"] = {
            "descriptive": rows("descriptive"), "tests": rows("tests"),
            "ordinal": {"friedman": rows("friedman"), "wilcoxon": rows("wilcoxon")},
            "scale": scales.pop() if len(scales) == 1 else None,
            "phases": [{"phase": q["phase"], "scale": q["scale"], "questions": q["questions"],
                        "controllers": q["controllers"], "answers": q["answers"]} for q in qs]}
        tables["questionnaire_participant_means"] = [
            {"phase": q["phase"], "question": qq, "controller": c, "participant": p, "mean": v}
            for q in qs for qq, by_c in q["means"].items() for c, by_p in by_c.items()
            for p, v in by_p.items()]
        tables["questionnaire_descriptive"] = summary["questionnaire"]["descriptive"]
        tables["questionnaire_tests"] = [{**t, "stars": stats.stars(t["p_bonferroni"])}
                                         for t in summary["questionnaire"]["tests"]]
        tables["questionnaire_friedman"] = summary["questionnaire"]["ordinal"]["friedman"]
        tables["questionnaire_wilcoxon"] = summary["questionnaire"]["ordinal"]["wilcoxon"]
    else:
        absent["questionnaire"] = "no questionnaire answers (responses files) among the recordings"
    delays = stats.preferred_delays(data.sessions)
    if delays["n"]:
        summary["preferred_delay"] = delays
        tables["preferred_delay"] = [{"participant": p, **v}
                                     for p, v in delays["by_participant"].items()]
    elif data.source != readers.LEGACY:
        absent["preferred_delay"] = ("no session chose a delay (no delay_chosen event in a "
                                      "journal, no preferred_delay_s in a manifest)")
    sections.add_kind_sections(data.trials, summary, tables, data.keep_going, kinds)
    res.summary = _clean(summary)
    return res


def _usable_q0(value) -> bool:
    if isinstance(value, dict):
        value = value.get("value", value.get("q0"))
    return isinstance(value, int | float) and value > 0


def write_tables(tables: dict[str, list[dict]], out: Path) -> list[Path]:
    """Each table as ``tables/<name>.csv``, and all of them in ``tables/tables.json``."""
    folder = out / "tables"
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    clean = _clean(tables)  # once, for the CSVs and the JSON
    for name, rows in clean.items():
        path = folder / f"{name}.csv"
        header = columns.columns(name, rows)
        with path.open("w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, header)
            if header:  # a plug-in's empty table of unknown columns: an empty file
                w.writeheader()
            w.writerows(rows)
        written.append(path)
    path = folder / "tables.json"
    # no indent: json's C encoder only runs without one (5x faster on 2000 handshakes)
    path.write_text(json.dumps(clean), encoding="utf-8")
    return [*written, path]


def write_figures(res: Results, out: Path, pdf: bool = False) -> dict[str, Path]:
    """Every figure the data allows; name -> PNG path."""
    from orchestrator.analysis import plots

    figs: dict[str, Path] = {}
    folder = out / "figures"
    if res.handshakes and any(h.count for h in res.handshakes):
        figs["Handshakes by controller"] = plots.handshake_summary(
            res.handshakes, folder / "handshakes", pdf,
            min_handshake_s=res.summary["rules"]["min_handshake_s"])[0]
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
    for q in res.questionnaires:
        several = len(res.questionnaires) > 1
        name = f"Questionnaire, phase {q['phase']} (Fig. 6.3)" if several else QUESTIONNAIRE_FIGURE
        if q["controllers"]:
            figs[name] = plots.questionnaire_bars(
                q, folder / (f"questionnaire_{q['phase']}" if several else "questionnaire"),
                pdf)[0]
    return figs


def json_summary(res: Results) -> dict:
    """The ``--json`` object (the ``handshakes`` key holds count, mean_duration_s,
    mean_force_n and by_controller)."""
    return res.summary
