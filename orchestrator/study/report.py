"""``study analyze``: one report for the whole study, in the order of the thesis's chapter 6.

It takes the completed participants' sessions (withdrawn, incomplete and missing ones are
listed with the reason and left out), runs the single-session analysis of
``orchestrator.analysis.report`` on them, and adds what only a study has: the roster, the
question table (Table 6.1), one table per participant and the order effect.
"""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.analysis import report as single
from orchestrator.analysis.report_text import (
    SECTION_TITLES,
    agreement,
    fmt,
    force_weighting,
    markdown_table,
)
from orchestrator.core.exit_codes import ExitCode
from orchestrator.protocol.registry import Registry, or_installed
from orchestrator.study import order_effect
from orchestrator.study.roster import Study, StudyError, load_study
from orchestrator.study.state import ParticipantState, participant_states


def split(states: list[ParticipantState], include_aborted: bool = False
          ) -> tuple[list[ParticipantState], list[dict]]:
    """(participants analysed, the excluded ones with the reason); ``include_aborted`` also
    analyses the participants whose session ended early (their trials so far)."""
    used, excluded = [], []
    for s in states:
        if s.status == "completed" or (include_aborted and s.status == "aborted"
                                       and s.sessions):
            used.append(s)
            continue
        why = {"withdrawn": f"withdrawn: {s.note}",
               "missing data": f"missing data: {s.note}",
               "not started": "not started"}.get(
            s.status, f"{s.status}: {s.trials_done}/{s.trials_total} trials"
            + (f" ({s.note})" if s.note else ""))
        excluded.append({"participant": s.id, "status": s.status, "reason": why})
    return used, excluded


def _schedule_trials(manifest: dict) -> list[dict]:
    sched = manifest.get("schedule") or {}
    return list(sched.get("trials", []) if isinstance(sched, dict) else sched)


def _protocol_questions(session_dir: Path, reg: Registry) -> list[tuple[str, list[Any], int]]:
    """(phase, questions, scale) of each questionnaire phase of the protocol a session ran."""
    from orchestrator.protocol import ProtocolError, load_protocol

    try:
        protocol = load_protocol(session_dir / "protocol.yaml", reg)
    except ProtocolError:
        return []
    return [(p.name, list(p.questions), p.scale)
            for p, kind in zip(protocol.phases, protocol.kinds, strict=True)
            if kind.roles.questionnaire]


def outcome_name(phase: str, question: str, several: bool) -> str:
    """A question's outcome name: its id, or ``phase.id`` when several phases ask questions
    (two phases may both ask a Q1, on different scales)."""
    return f"{phase}.{question}" if several else question


def order_rows(data: Any, hs: list[Any], several: bool = False) -> list[order_effect.OrderRow]:
    """Every user-study trial with its position and predecessor, answers and mean F_h."""
    kinds = or_installed(data.kinds)  # the registry the dataset was read with
    schedules: dict[str, list[tuple[int, str]]] = {}
    for s in data.sessions:
        seq = [(int(t["index"]), str(t["controller"])) for t in _schedule_trials(s.manifest)
               if kinds.counterbalanced(t.get("kind"))]
        if seq:
            schedules[s.participant] = seq
    answers = {(r.participant, int(r.trial)): {outcome_name(r.phase, q, several): v
                                               for q, v in r.answers.items()}
               for r in data.responses}
    force = {(h.trial.participant, int(h.trial.index)):
             (h.force_sum / h.n_contact if h.n_contact else float("nan")) for h in hs}
    return order_effect.trial_rows(schedules, answers, force)


def participant_tables(rows: list[order_effect.OrderRow], hs: list[Any],
                       questions: list[str]) -> dict[str, list[dict]]:
    """participant -> rows per controller: trials, mean answer per question, handshakes,
    mean F_h in contact."""
    count: dict[tuple[str, str], int] = {}
    for h in hs:
        key = (h.trial.participant, h.trial.controller)
        count[key] = count.get(key, 0) + h.count
    out: dict[str, list[dict]] = {}
    for p in sorted({r.participant for r in rows}):
        mine = [r for r in rows if r.participant == p]
        table = []
        for c in sorted({r.controller for r in mine}):
            cell = [r for r in mine if r.controller == c]
            row: dict[str, Any] = {"controller": c, "trials": len(cell),
                                   "positions": " ".join(str(r.position) for r in cell)}
            for q in [*questions, order_effect.FORCE]:
                vals = [r.outcomes[q] for r in cell if q in r.outcomes]
                name = "mean_force_n" if q == order_effect.FORCE else q
                row[name] = float(np.mean(vals)) if vals else float("nan")
            row["handshakes"] = count.get((p, c), 0)
            table.append(row)
        out[p] = table
    return out


def recordings(sessions: list[Path]) -> list[Path]:
    """The trial files and answers of the sessions; the partial file a resumed trial left
    (``...-interrupted-K.csv``) is kept on disk but is not a trial of the study."""
    from orchestrator.analysis.dataset import TRIAL_NAME, responses_files

    files: list[Path] = []
    for folder in sessions:
        files += sorted(f for f in folder.glob("*.csv")
                        if TRIAL_NAME.match(f.name) and "-interrupted-" not in f.name)
        files += responses_files(folder)
    return files


def analyse_study(study_dir: Path, *, out: Path | None = None, pdf: bool = False,
                  as_json: bool = False, options: Any = None,
                  reg: Registry | None = None) -> ExitCode:
    """Analyse, write ``report.md``, tables and figures; StudyError (exit 2) when nothing is
    usable. ``options`` (dataset.LoadOptions) picks a protocol version or pools them."""
    from orchestrator.analysis import dataset, provenance
    from orchestrator.analysis.errors import AnalysisInputError

    kinds = or_installed(reg if reg is not None else getattr(options, "kinds", None))
    options = options or dataset.LoadOptions(kinds=kinds)
    study = load_study(study_dir)
    states = participant_states(study, kinds)
    used, excluded = split(states, options.include_aborted)
    if not used:
        raise StudyError(f"{study.path}: no participant has completed the study yet, nothing "
                         "to analyse; `handshake study status` says who is next")
    sessions = [s.sessions[-1].path for s in used]
    out = Path(out) if out is not None else study.path / "analysis"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            data = dataset.load(recordings(sessions), progress=dataset.rich_progress(),
                                options=options)
        except AnalysisInputError as exc:
            raise StudyError(f"handshake study analyze: {exc}") from None
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    # a participant whose session the choice left out (another protocol version) is excluded
    skipped = {s.path: why for s, why in data.skipped_sessions}
    for st in [st for st in used if st.sessions[-1].path in skipped]:
        used.remove(st)
        excluded.append({"participant": st.id, "status": st.status,
                         "reason": skipped[st.sessions[-1].path]})
    try:  # a kind's own report can refuse its files
        res = single.analyse(data)
    except AnalysisInputError as exc:
        raise StudyError(f"handshake study analyze: {exc}") from None
    phases = _protocol_questions(sessions[0], kinds)
    several = len(phases) > 1
    qids = [outcome_name(ph, q.id, several) for ph, questions, _ in phases for q in questions
            ] or sorted({k for r in data.responses for k in r.answers})
    rows = order_rows(data, res.handshakes, several)
    effects = order_effect.analyse(rows, [*qids, order_effect.FORCE])
    per = participant_tables(rows, res.handshakes, qids)
    roster = [{"participant": s.id, "session": str(s.sessions[-1].path.relative_to(study.path)),
               "trials": f"{s.trials_done}/{s.trials_total}", "q0": s.q0,
               "order": " ".join(s.controller_order)} for s in used]
    tables = res.tables
    tables["study_participants"] = roster
    tables["study_excluded"] = excluded
    tables["questions_table_6_1"] = [{"phase": ph, "id": q.id, "text": q.text, "low (1)": q.low,
                                      "high": q.high, "scale": f"1-{scale}"}
                                     for ph, questions, scale in phases for q in questions]
    tables["order_effect"] = effects
    tables["order_trials"] = order_effect.frame(rows).to_dict("records") if rows else []
    for p, t in per.items():
        tables[f"participant_{p}"] = t
    out.mkdir(parents=True, exist_ok=True)
    single.write_tables(tables, out)
    figures = single.write_figures(res, out, pdf)
    if rows:
        figures["Order effect (position and carry-over)"] = order_effect.plot(
            rows, [*qids, order_effect.FORCE], effects, out / "figures" / "order_effect", pdf)[0]
    summary = {"study": str(study.path), "protocol": study.protocol_name,
               "protocol_sha256": study.protocol_sha256, "design": study.design,
               "participants_used": [s.id for s in used], "excluded": excluded,
               "order_effect": effects, **res.summary}
    summary = single._clean(summary)
    (out / "summary.json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    path = write_report(study, res, tables, figures, per, out)
    if as_json:
        print(json.dumps(summary))
    else:
        print(f"{len(used)} participants analysed, {len(excluded)} excluded"
              + "".join(f"\n  {e['participant']}: {e['reason']}" for e in excluded))
        for e in effects:
            if "position_p" in e:
                warned = " (the fit warned, so read these p with care: see the report's " \
                         "note)" if e.get("note") else ""
                print(f"order effect on {e['outcome']}: position p = {e['position_p']:.3g}, "
                      f"previous controller p = {e.get('previous_p', float('nan')):.3g}"
                      f"{warned}")
        print(f"report: {path}")
    left_out = provenance.left_out(data, res.summary, "handshake study analyze")
    for line in left_out:
        print(line, file=sys.stderr)
    return ExitCode.FAILED if left_out else ExitCode.OK


def _fig(figures: dict[str, Path], key: str, out: Path) -> str:
    p = figures.get(key)
    return f"\n![{key}]({p.relative_to(out)})\n" if p is not None else ""


def write_report(study: Study, res: Any, tables: dict[str, list[dict]],
                 figures: dict[str, Path], per: dict[str, list[dict]], out: Path) -> Path:
    """``report.md``: roster, Table 6.1, 6.1.1, 6.1.2, delay, per participant, order effect."""
    s = res.summary
    h = s["handshakes"]
    excluded = tables["study_excluded"]
    parts = [f"# Study report: {study.path.name}\n\n",
             f"Protocol `{study.protocol_name}` (SHA-256 `{study.protocol_sha256[:16]}...`), "
             f"{study.design} design, {len(tables['study_participants'])} participants "
             f"analysed, {len(excluded)} excluded.\n",
             "\n## Participants\n", markdown_table(tables["study_participants"]),
             "\n### Excluded from the analysis\n",
             markdown_table(excluded, ["participant", "status", "reason"])]
    questions = tables["questions_table_6_1"]
    several = len({q["phase"] for q in questions}) > 1
    if questions:
        scales = sorted({q["scale"] for q in questions})
        parts += ["\n## Questions (Table 6.1), answered on a "
                  f"{' or '.join(scales)} Likert scale\n",
                  markdown_table(questions, [*(["phase"] if several else []), "id", "text",
                                             "low (1)", "high", "scale"])]
    parts += ["\n## Handshake statistics (6.1.1)\n\n",
              f"{h['count']} handshakes in {h['n_trials']} trials, mean duration "
              f"{fmt(h['mean_duration_s'])} s, mean F_h in contact "
              f"{fmt(h['mean_force_n'])} N.\n",
              markdown_table(tables["handshakes_by_controller"],
                             ["controller", "count", "n_trials", "per_trial", "mean_duration_s",
                              "mean_force_n"])]
    if s["force_comparison"]:
        parts += ["\n### F_h between controllers (C2 vs C3)\n",
                  markdown_table(s["force_comparison"],
                                 ["a", "b", "test", "n_a", "n_b", "mean_a", "sd_a", "mean_b",
                                  "sd_b", "t", "df", "p", "effect", "effect_size"]),
                  f"\n{force_weighting(s['rules']['weight'])}\n"]
        parts += [f"\n- {c['a']} vs {c['b']}: {c['note']}{agreement(c)}.\n"
                  for c in s["force_comparison"]]
    parts.append(_fig(figures, "Handshakes by controller", out))
    if "questionnaire" in s:
        ph = ["phase"] if several else []
        parts += ["\n## How the controllers are rated (6.1.2)\n\n"
                  + ("Each questionnaire phase is analysed on its own (its questions, scale and "
                     "controllers).\n\n" if several else "") + "### Likert means by controller\n",
                  markdown_table(s["questionnaire"]["descriptive"],
                                 [*ph, "question", "controller", "n", "M", "SD",
                                  "ci95_half_width"]),
                  "\n### Paired t-tests between all controller pairs, Bonferroni-corrected\n",
                  markdown_table(tables["questionnaire_tests"],
                                 [*ph, "question", "a", "b", "n", "t", "df", "p", "p_bonferroni",
                                  "stars", "note"]),
                  *(_fig(figures, k, out) for k in figures if k.startswith("Questionnaire"))]
    if "preferred_delay" in s:
        d = s["preferred_delay"]
        parts += ["\n## Delay preference (4.3.3)\n",
                  f"Mean preferred delay {fmt(d['mean_s'])} s (n = {d['n']}).\n",
                  markdown_table(tables["preferred_delay"], ["participant", "delay_s"])]
    parts.append("\n## Per participant\n")
    for p, t in per.items():
        parts += [f"\n### {p}\n", markdown_table(t)]
    parts += ["\n## Order effect\n\n",
              "Counterbalancing makes order measurable. Per outcome, a linear mixed model "
              "(statsmodels `mixedlm`, random intercept per participant) "
              "`y ~ C(controller) + position + C(previous)` over the trials that have a "
              "predecessor; Wald tests per term. A small p for `position` means answers or "
              "F_h drift over the session; for `previous`, that the controller just before "
              "carries over.\n",
              markdown_table(tables["order_effect"],
                             ["outcome", "n_participants", "n_trials", "position_slope",
                              "position_chi2", "position_df", "position_p", "previous_chi2",
                              "previous_df", "previous_p", "note"]),
              _fig(figures, "Order effect (position and carry-over)", out)]
    shown = {"Handshakes by controller", "Order effect (position and carry-over)"}
    rest = [k for k in figures if k not in shown and not k.startswith("Questionnaire")]
    if rest:  # the chapter-4 analyses of step, pseudorandom and force-map trials
        parts.append("\n## Other figures (chapter 4)\n")
        parts += [_fig(figures, k, out) for k in rest]
    if s["absent"]:
        parts.append("\n## Not in this report\n\n")
        parts += [f"- {SECTION_TITLES.get(k, k)}: {why}.\n" for k, why in s["absent"].items()]
    parts.append("\n## Tables\n")
    parts += [f"- [{n}](tables/{n}.csv)\n" for n in tables]
    path = out / "report.md"
    path.write_text("".join(parts), encoding="utf-8")
    return path
