"""``report.md``: what was used, the rules, then every result, and why a part is absent."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Protocol

from orchestrator.analysis import legacy, sections  # sections: the plug-in kinds' own


class Results(Protocol):
    """What the report reads of report.Results (which imports this module)."""

    summary: dict[str, Any]
    tables: dict[str, list[dict[str, Any]]]

SECTION_TITLES = {
    "handshakes": "Handshakes (6.1.1)", "transient": "Transient filter (4.2.2)",
    "force_map": "Force map (4.5)", "questionnaire": "Questionnaire (6.1.2)",
    "preferred_delay": "Delay preference (4.3.3)",
    "force_comparison": "Force between controllers (6.1.1)",
}


def fmt(v) -> str:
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
    lines += ["| " + " | ".join(fmt(r.get(c)) for c in columns) + " |" for r in rows]
    return "\n" + "\n".join(lines) + "\n\n"


def _used(res: Results) -> list[str]:
    s = res.summary
    parts = ["\n## What was used\n"]
    if s.get("read"):
        parts += [f"\n{legacy.mapping_sentence(s['controller_map'])}\n",
                  markdown_table(s["read"], ["experiment", "files", "rows", "flagged",
                                             "skipped"])]
    if s["sessions"] or s["skipped_sessions"]:
        parts += ["\n### Sessions used\n",
                  markdown_table(s["sessions"], ["participant", "protocol", "status", "trials",
                                                 "q0", "session"])]
        parts += ["\n### Sessions skipped\n",
                  markdown_table(s["skipped_sessions"], ["participant", "session", "reason"])]
    if s["widened"]:
        parts += [f"\n{w}.\n" for w in s["widened"]]
    if s["skipped_files"]:
        parts += ["\n### Files skipped\n",
                  markdown_table(s["skipped_files"], ["file", "reason"])]
    if s["dropped_rows"]:
        parts += ["\n### Rows dropped (`--keep-going`)\n",
                  markdown_table(s["dropped_rows"], ["file", "reason", "rows"])]
    if s.get("flagged_rows"):
        parts += ["\n### Rows read as recorded, flagged\n\nThe original rig did not clamp "
                  "its references; the hand clamped them to its own range. These rows are "
                  "analysed as they were recorded.\n",
                  markdown_table(s["flagged_rows"], ["file", "reason", "rows"])]
    if s["flags"]:
        parts += ["\n### Impossible constant columns\n",
                  markdown_table(s["flags"], ["experiment", "flag", "files", "first_file"])]
    return parts


def _handshakes(res: Results) -> list[str]:
    s = res.summary
    h, r, fr = s["handshakes"], s["rules"], s["handshakes"]["fragments"]
    parts = ["\n## Handshakes (6.1.1)\n\n",
             f"Rules: {r['recipe']} recipe; count `{r['count']}`, duration `{r['duration']}`, "
             f"weight `{r['weight']}` ({r['weight_means']}), minimum handshake "
             f"{r['min_handshake_s']:g} s, merge gap {r['merge_gap_s']:g} s.\n\n",
             f"{h['count']} handshakes in {h['n_trials']} trials of {h['n_participants']} "
             f"participants ({fmt(h['per_trial'])} per trial), mean duration "
             f"{fmt(h['mean_duration_s'])} s, mean F_h {fmt(h['mean_force_n'])} N "
             f"(weight: {r['weight_means']}).\n\n",
             f"Before the rules there were {fr['stretches']} stretches of contact: "
             f"{fr['at_most_10_ms']} of 10 ms or less, {fr['under_0_1_s']} under 0.1 s, the "
             f"shortest {fmt(fr['shortest_s'] * 1000 if fr['shortest_s'] else None)} ms; "
             f"{fr['merged']} merged, {fr['dropped_short']} dropped as too short, "
             f"{fr['unterminated_not_counted']} unterminated last stretches not counted.\n"]
    if "thesis_6_1_1" in h:
        t = h["thesis_6_1_1"]
        same = (h["count"] == t["count"] and round(h["mean_duration_s"] or 0, 1)
                == t["mean_duration_s"] and round(h["mean_force_n"] or 0, 1) == t["mean_force_n"])
        parts.append(f"\nThe thesis (6.1.1) reports {t['count']} handshakes, "
                     f"{t['mean_duration_s']} s and {t['mean_force_n']} N; under its rules "
                     f"these recordings give {h['count']}, {fmt(h['mean_duration_s'])} s and "
                     f"{fmt(h['mean_force_n'])} N"
                     + (": the same figures.\n" if same else ": they differ.\n"))
    cols = ["count", "n_trials", "n_participants", "per_trial", "mean_duration_s",
            "mean_force_n", "weight"]
    parts += ["\n### By controller\n",
              markdown_table(res.tables["handshakes_by_controller"], ["controller", *cols]),
              "\n### By participant\n",
              markdown_table(res.tables["handshakes_by_participant"], ["participant", *cols])]
    if s["force_comparison"]:
        parts += ["\n## Force between controllers\n",
                  markdown_table(s["force_comparison"],
                                 ["a", "b", "test", "unit", "n_a", "n_b", "mean_a", "sd_a",
                                  "mean_b", "sd_b", "t", "df", "p", "effect", "effect_size"]),
                  "\nThe thesis used a t-test; here it is paired by participant when every "
                  "participant has both controllers, Welch's otherwise. "
                  f"{force_weighting(r['weight'])}\n"]
        parts += [f"\n- {c['a']} vs {c['b']}: {c['note']}{agreement(c)}.\n"
                  for c in s["force_comparison"]]
    return parts


#: how a participant's own mean F_h is weighted, per --weight (the comparison's unit)
WITHIN = {"samples": "every in-contact sample of the participant weighs the same",
          "participants": "every in-contact sample of the participant weighs the same",
          "trials": "the mean of the participant's per-trial means",
          "handshakes": "the mean of the participant's per-handshake means"}


def force_weighting(weight: str) -> str:
    """What mean_a and mean_b are, and how they relate to the by-controller table."""
    text = (f"mean_a and mean_b are means over participants of each participant's mean F_h "
            f"({WITHIN[weight]}): the test needs one value per participant. ")
    if weight == "participants":
        return text + "That is the weighting of the by-controller table, so the two agree."
    return text + (f"The by-controller table weights by {weight} over all participants "
                   "together, so the two agree only when every participant contributes as "
                   "many of them; each row below says where they differ.")


def agreement(c: dict) -> str:
    """Where the comparison's means differ from the by-controller table's, and why."""
    if "mean_a" not in c:
        return ""
    off = [(x, c[f"mean_{k}"], c.get(f"table_mean_{k}")) for k, x in (("a", c["a"]),
                                                                     ("b", c["b"]))]
    off = [(x, m, t) for x, m, t in off if t is not None and abs(m - t) > 5e-4 * max(abs(t), 1)]
    if not off:
        return ""
    where = ", ".join(f"{x} {fmt(m)} N here, {fmt(t)} N in the by-controller table"
                      for x, m, t in off)
    why = ("the test's unit is the handshake mean, not the participant"
           if c.get("unit") == "handshake mean" else "participants contribute unequal numbers "
           "of trials, handshakes or samples")
    return f" ({where}: {why})"


def _delay_test(res: Results) -> list[str]:
    d = res.summary.get("delay_test")
    if not d:
        return []
    return ["\n## Delay-preference test (original rig)\n\n",
            f"{d['files']} files, {d['count']} handshakes, kept apart from the controllers. "
            "The original files do not record the delay that was tried"
            + (" (their fifth column holds a constant)" if d["fifth_column_constant"] else "")
            + ", so no preferred delay can be computed from them.\n",
            markdown_table(res.tables["delay_test"],
                           ["participant", "file", "count", "mean_duration_s", "mean_force_n",
                            "weight"])]


def _questionnaire(res: Results) -> list[str]:
    q = res.summary["questionnaire"]
    phases = q.get("phases") or [{"phase": "", "scale": q["scale"], "controllers": True}]
    parts = ["\n## Questionnaire (6.1.2)\n\n"]
    if len(phases) > 1:
        parts.append(f"{len(phases)} questionnaire phases, each analysed on its own: its own "
                     "questions, scale and controllers.\n")
    sub = "####" if len(phases) > 1 else "###"
    for ph in phases:
        def mine(rows: list[dict], name: str = ph["phase"]) -> list[dict]:
            return [r for r in rows if r.get("phase", "") == name]

        if len(phases) > 1:
            parts.append(f"\n### Phase {ph['phase'] or '(not named)'}\n\n")
        parts.append(f"Answers on a 1-{ph['scale']} scale; M, SD and n over participant means.\n")
        if not ph["controllers"]:
            parts.append("\nThis phase runs no controller: its answers are summarised per "
                         "question, and nothing is compared.\n")
            parts.append(markdown_table(mine(q["descriptive"]), ["question", "n", "M", "SD"]))
            continue
        parts += [markdown_table(mine(q["descriptive"]), ["question", "controller", "n", "M",
                                                          "SD"]),
                  f"\n{sub} Paired t-tests, Bonferroni-corrected (the thesis's method)\n",
                  markdown_table(mine(res.tables["questionnaire_tests"]),
                                 ["question", "a", "b", "n", "t", "df", "p", "p_bonferroni",
                                  "stars", "note"]),
                  f"\n{sub} Ordinal tests: Friedman, and Wilcoxon signed-rank pairs with Holm's "
                  "correction\n\nLikert answers are ordinal; these tests do not assume "
                  "interval data. The t-tests above stay the method that reproduces the "
                  "thesis's figures.\n",
                  markdown_table(mine(q["ordinal"]["friedman"]),
                                 ["question", "k", "n", "chi2", "df", "p", "note"]),
                  markdown_table(mine(q["ordinal"]["wilcoxon"]),
                                 ["question", "a", "b", "n", "W", "p", "p_holm", "note"])]
    return parts


def write_report(res: Results, out: Path, figures: dict[str, Path]) -> Path:
    """``report.md``: the inputs used, the summary tables, links to every table and figure."""
    s = res.summary
    tw = (f"transient window TW = {s['tw_s']:g} s" if s["tw_s"] is not None
          else "no transient window applied (no step or pseudorandom trials)")
    parts = ["# Handshake analysis\n\n",
             f"Source format: `{s['source']}`; trials read per experiment: "
             f"{', '.join(f'{k} {n}' for k, n in s['trials_by_experiment'].items()) or 'none'}"
             f"; {tw}.\n",
             *_used(res)]
    if "handshakes" not in s["absent"]:
        parts += _handshakes(res)
    parts += _delay_test(res)
    for kind, info in (s.get("transient") or {}).items():
        parts += [f"\n## {kind} trials: transient filter\n",
                  f"{info['holds']} holds in {info['steps']} steps; at TW = {info['tw_s']:g} s "
                  f"the std of F_h falls by {100 * (info['share_removed'] or 0):.1f} % "
                  "(mean over steps; thesis: 62.9 %).\n\n### Participant average per step (4.4)"
                  "\n\nMean over participants (n per step in `n_participants`).\n",
                  markdown_table(res.tables[f"step_average_{kind}"])]
    if "force_map" in s:
        fm = s["force_map"]
        parts += ["\n## Force map (4.5)\n",
                  f"`q_ref - q0 = {fm['cubic'][0]:.4g} F^3 {fm['cubic'][1]:+.4g} F^2 "
                  f"{fm['cubic'][2]:+.4g} F`, R² = {fmt(fm['r2'])}, RMSE {fmt(fm['rmse'])} "
                  f"ticks, {fm['points']} points (thesis: 0.02, -2.86, 157.2).\n\n"
                  f"```yaml\ncalibration: {{force_map: [{fm['cubic'][0]:.6g}, "
                  f"{fm['cubic'][1]:.6g}, {fm['cubic'][2]:.6g}]}}\n```\n"]
    if "questionnaire" in s:
        parts += _questionnaire(res)
    if "preferred_delay" in s:
        d = s["preferred_delay"]
        parts += ["\n## Delay preference (4.3.3)\n",
                  f"Mean preferred delay {fmt(d['mean_s'])} s (SD {fmt(d['sd_s'])}, "
                  f"n = {d['n']}; thesis: 0.12 s).\n",
                  markdown_table(res.tables["preferred_delay"],
                                 ["participant", "delay_s", "source"])]
    parts += sections.markdown(s, res.tables, markdown_table)
    if s["absent"]:
        parts.append("\n## Not in this report\n\n")
        parts += [f"- {SECTION_TITLES.get(k, k)}: {why}.\n" for k, why in s["absent"].items()]
    parts.append("\n## Figures\n")
    parts += [f"- [{name}]({p.relative_to(out)})\n\n  ![{name}]({p.relative_to(out)})\n"
              for name, p in figures.items()]
    parts.append("\n## Tables\n")
    parts += [f"- [{n}](tables/{n}.csv)\n" for n in res.tables]
    parts.append("- [all tables as JSON](tables/tables.json)\n")
    path = out / "report.md"
    path.write_text("".join(parts), encoding="utf-8")
    return path
