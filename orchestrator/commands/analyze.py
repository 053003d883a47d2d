"""``handshake analyze PATH...``: recordings -> report, tables (CSV, JSON) and figures."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

from orchestrator.core.exit_codes import ExitCode


def positive_seconds(text: str) -> float:
    """An argparse type: a number of seconds greater than 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be greater than 0 s, got {text}")
    return value


def non_negative_seconds(text: str) -> float:
    """An argparse type: seconds, 0 or more."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be 0 s or more, got {text}")
    return value


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the analyze options."""
    from orchestrator.analysis import rules

    parser.add_argument("paths", nargs="+", type=Path, metavar="PATH",
                        help="session folders, trial CSVs, or a folder of original-rig files")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: analysis/ beside the first PATH)")
    parser.add_argument("--format", dest="fmt", choices=("auto", "session", "legacy-ros"),
                        default="auto", help="input format (default: detect)")
    parser.add_argument("--pdf", action="store_true", help="also write the figures as PDF")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object instead of the summary table")
    parser.add_argument("--tw", type=positive_seconds, default=1.0,
                        help="transient window TW in seconds, > 0 (default 1.0)")
    parser.add_argument("--compare", action="append", default=[], metavar="A,B",
                        help="also compare F_h between two controllers (repeatable; "
                        "C2,C3 is always compared when present)")
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")
    rule = parser.add_argument_group(
        "handshake rules", "how contact stretches become handshakes and how means are "
        "weighted (defaults and why: docs/analysis.md); each option overrides the recipe")
    rule.add_argument("--recipe", choices=tuple(rules.RECIPES), default="default",
                      help="a named set of rules: 'thesis' reproduces 6.1.1 (count separators, "
                      "duration = contact time / count, F_h = mean of per-trial means, no "
                      "merging or minimum); default: the rules for new studies")
    rule.add_argument("--min-handshake-s", type=non_negative_seconds, default=None,
                      metavar="S", help="drop stretches of contact shorter than S seconds "
                      "(default 0.2)")
    rule.add_argument("--merge-gap-s", type=non_negative_seconds, default=None, metavar="S",
                      help="join stretches split by a gap without contact shorter than S "
                      "seconds (default 0.05; session recordings only)")
    rule.add_argument("--count", choices=rules.COUNTS, default=None,
                      help="separators: a stretch that runs to the end of its file is not a "
                      "handshake; stretches: it is (default)")
    rule.add_argument("--weight", choices=rules.WEIGHTS, default=None,
                      help="how means are weighted (default participants: the mean of the "
                      "participants' means)")
    rule.add_argument("--duration", choices=rules.DURATIONS, default=None,
                      help="mean duration per handshake (default), or the total in-contact "
                      "time over the count")
    rig = parser.add_argument_group("original-rig recordings")
    rig.add_argument("--controller-map", default=None, metavar="FOLDER=C,...",
                     help="which folder holds which controller's trials "
                     "(default 1=C1,2=C2,3=C3,4=C4,5=C5)")
    add_choice_arguments(parser)


def add_choice_arguments(parser: argparse.ArgumentParser, study: bool = False) -> None:
    """The "which recordings" options, shared by ``analyze`` and ``study analyze``
    (``study``): every option the analysis's messages suggest is one of these."""
    from orchestrator.commands.options import sha_prefix

    pick = parser.add_argument_group("which recordings")
    pick.add_argument("--keep-going", action="store_true",
                      help="drop rows with impossible values and skip unreadable files, list "
                      "them, and exit 1 instead of stopping at the first (exit 2)")
    pick.add_argument("--include-aborted", action="store_true",
                      help="also analyse the participants whose session ended early, with "
                      "their trials so far (default: completed only)" if study else
                      "also use sessions that did not complete (default: completed only)")
    pick.add_argument("--allow-mixed-protocols", action="store_true",
                      help="pool sessions of different protocols, or of different versions "
                      "(SHA-256) of one protocol (default: refuse)")
    pick.add_argument("--protocol", default=None, metavar="NAME",
                      help="use only the sessions of the protocol NAME")
    pick.add_argument("--protocol-sha", type=sha_prefix, default=None, metavar="SHA",
                      help="use only the sessions of one version of the protocol: those whose "
                      "protocol SHA-256 starts with SHA (6 or more hex digits, as the error "
                      "and the report's sessions table show them)")


def choice_options(args: argparse.Namespace, fmt: str = "auto"):
    """The dataset.LoadOptions the "which recordings" options ask for."""
    from orchestrator.analysis import dataset
    from orchestrator.commands import loaded_registry

    return dataset.LoadOptions(fmt=fmt, kinds=loaded_registry(), keep_going=args.keep_going,
                               include_aborted=args.include_aborted,
                               allow_mixed_protocols=args.allow_mixed_protocols,
                               protocol=args.protocol, protocol_sha=args.protocol_sha)


def _print_summary(summary: dict, out: Path) -> None:
    from rich.table import Table

    from orchestrator.operator.table_console import table_console

    console = table_console()
    h = summary["handshakes"]
    r = summary["rules"]
    table = Table(title=f"Handshakes ({summary['source']}, {h['n_trials']} trials; "
                  f"means weighted by {r['weight']})")
    for col in ("group", "count", "trials", "per trial", "mean duration (s)", "mean F_h (N)"):
        table.add_column(col, justify="right")

    def row(name: str, v: dict) -> None:
        def f(x):
            return "-" if x is None else f"{x:.3g}" if isinstance(x, float) else str(x)
        table.add_row(name, f(v["count"]), f(v["n_trials"]), f(v["per_trial"]),
                      f(v["mean_duration_s"]), f(v["mean_force_n"]))

    for c, v in h["by_controller"].items():
        row(c, v)
    row("all", h)
    console.print(table)
    console.print(f"rules: {r['recipe']} recipe, count {r['count']}, duration {r['duration']}, "
                  f"minimum {r['min_handshake_s']:g} s, merge gap {r['merge_gap_s']:g} s; "
                  f"{h['fragments']['dropped_short']} fragment(s) dropped")
    if "thesis_6_1_1" in h:
        t = h["thesis_6_1_1"]
        console.print(f"thesis 6.1.1: {t['count']} handshakes, {t['mean_duration_s']} s, "
                      f"{t['mean_force_n']} N; here {h['count']}, {h['mean_duration_s']:.3g} s, "
                      f"{h['mean_force_n']:.3g} N")
    flagged = sum(r["rows"] for r in summary.get("flagged_rows", []))
    if flagged:
        files = len({r["file"] for r in summary["flagged_rows"]})
        console.print(f"read as recorded: {flagged} row(s) in {files} file(s) flagged, a "
                      "closure outside the hand's range (see the report)")
    if summary["sessions"] or summary["skipped_sessions"]:
        console.print(f"sessions: {len(summary['sessions'])} used, "
                      f"{len(summary['skipped_sessions'])} skipped (see the report)")
    for section, why in summary["absent"].items():
        console.print(f"no {section.replace('_', ' ')}: {why}")
    for c in summary.get("force_comparison", []):
        if c.get("test") != "none":
            console.print(f"F_h {c['a']} vs {c['b']}: {c['test']}, t({c['df']:.3g}) = "
                          f"{c['t']:.3g}, p = {c['p']:.3g}, {c['effect']} = "
                          f"{c['effect_size']:.3g}")
    for kind, info in (summary.get("transient") or {}).items():
        share = info["share_removed"]
        console.print(f"{kind}: {info['steps']} steps, TW = {info['tw_s']:g} s removes "
                      f"{'-' if share is None else f'{100 * share:.1f} %'} of the std of F_h")
    if "force_map" in summary:
        fm = summary["force_map"]
        console.print(f"force map: [{', '.join(f'{a:.4g}' for a in fm['cubic'])}], "
                      f"R² = {fm['r2']:.4f}")
    if "questionnaire" in summary:
        sig = [t for t in summary["questionnaire"]["tests"]
               if t["p_bonferroni"] is not None and t["p_bonferroni"] < 0.05]
        console.print(f"questionnaire: {len(sig)} significant pair(s) after Bonferroni"
                      + "".join(f"\n  {_phase(t)}{t['question']} {t['a']} vs {t['b']}: "
                                f"t({t['df']:.0f}) = "
                                f"{t['t']:.3g}, p_corr = {t['p_bonferroni']:.3g}" for t in sig))
    if "preferred_delay" in summary:
        d = summary["preferred_delay"]
        console.print(f"preferred delay: mean {d['mean_s']:.3g} s over {d['n']} participants")
    console.print(f"report: {out / 'report.md'}")


def _phase(row: dict) -> str:
    """``phase: `` before a questionnaire row's question, when the row names its phase."""
    return f"{row['phase']}: " if row.get("phase") else ""


def _out_problem(out: Path) -> str | None:
    """Why ``out`` cannot be the output folder, or None."""
    if out.exists() and not out.is_dir():
        return f"--out {out} is an existing file; name a folder"
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        return f"--out {out} is not writable ({exc.strerror or exc}); name another folder"
    return None


def _rules(args: argparse.Namespace):
    from orchestrator.analysis import rules

    return rules.recipe(args.recipe, min_handshake_s=args.min_handshake_s,
                        merge_gap_s=args.merge_gap_s, count=args.count, weight=args.weight,
                        duration=args.duration)


def run(args: argparse.Namespace) -> int:
    """Read, analyse, write; exit 2 on bad input, 1 when --keep-going left something out."""
    from orchestrator.analysis import dataset, legacy, provenance, readers, report
    from orchestrator.analysis.errors import AnalysisInputError

    def refuse(message: str) -> int:
        print(f"handshake analyze: {message}", file=sys.stderr)
        return ExitCode.BAD_INPUT

    pairs = []
    for spec in args.compare:
        parts = [p.strip() for p in spec.split(",")]
        if len(parts) != 2 or not all(parts):
            return refuse(f"--compare wants A,B, got {spec!r}")
        pairs.append((parts[0], parts[1]))
    options = choice_options(args, args.fmt)
    if args.controller_map is not None:
        try:
            options.controller_map = legacy.parse_controller_map(args.controller_map)
        except ValueError as exc:
            return refuse(str(exc))
    out = args.out or (args.paths[0].resolve().parent / "analysis")
    if (problem := _out_problem(out)) is not None:
        return refuse(problem)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            data = dataset.load(args.paths, progress=dataset.rich_progress(), options=options)
        except AnalysisInputError as exc:
            return refuse(str(exc))
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    rules_ = _rules(args)
    if data.source == readers.LEGACY and args.merge_gap_s:
        return refuse("--merge-gap-s cannot apply to original-rig recordings: they hold one "
                      "all-zero row between handshakes whatever the real gap was; use "
                      "--min-handshake-s to drop fragments")
    known = sorted({t.controller for t in data.trials if t.controller})
    for a, b in pairs:
        unknown = [c for c in (a, b) if c not in known]
        if unknown:
            return refuse(f"--compare {a},{b}: no controller {unknown[0]!r} in the data "
                          f"(controllers: {', '.join(known) or 'none'})")
    try:  # a kind's own report, or answers on two scales, can still refuse the data
        res = report.analyse(data, tw_s=args.tw, compare=pairs, rules_=rules_)
    except AnalysisInputError as exc:
        return refuse(str(exc))
    report.write_tables(res.tables, out)
    figures = {} if args.no_figures else report.write_figures(res, out, args.pdf)
    report.write_report(res, out, figures)
    (out / "summary.json").write_text(json.dumps(res.summary, indent=1), encoding="utf-8")
    if args.json:
        print(json.dumps(report.json_summary(res)))
    else:
        _print_summary(res.summary, out)
    left_out = provenance.left_out(data, res.summary)
    for line in left_out:
        print(line, file=sys.stderr)
    return ExitCode.FAILED if left_out else ExitCode.OK
