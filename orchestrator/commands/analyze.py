"""``handshake analyze PATH...``: recordings -> report, tables (CSV, JSON) and figures."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

from orchestrator.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the analyze options."""
    parser.add_argument("paths", nargs="+", type=Path, metavar="PATH",
                        help="session folders, trial CSVs, or a folder of original-rig files")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: analysis/ beside the first PATH)")
    parser.add_argument("--format", dest="fmt", choices=("auto", "session", "legacy-ros"),
                        default="auto", help="input format (default: detect)")
    parser.add_argument("--pdf", action="store_true", help="also write the figures as PDF")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object instead of the summary table")
    parser.add_argument("--tw", type=float, default=1.0,
                        help="transient window TW in seconds (default 1.0)")
    parser.add_argument("--compare", action="append", default=[], metavar="A,B",
                        help="also compare F_h between two controllers (repeatable; "
                        "C2,C3 is always compared when present)")
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")


def _print_summary(summary: dict, out: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    h = summary["handshakes"]
    table = Table(title=f"Handshakes ({summary['source']}, {summary['trials']} trials)")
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
                      + "".join(f"\n  {t['question']} {t['a']} vs {t['b']}: t({t['df']:.0f}) = "
                                f"{t['t']:.3g}, p_corr = {t['p_bonferroni']:.3g}" for t in sig))
    if "delay_preference" in summary:
        d = summary["delay_preference"]
        console.print(f"preferred delay: mean {d['mean_s']:.3g} s over {d['n']} participants")
    console.print(f"report: {out / 'report.md'}")


def run(args: argparse.Namespace) -> int:
    """Read, analyse, write; exit 2 on bad input."""
    from orchestrator.analysis import dataset, report
    from orchestrator.analysis.errors import AnalysisInputError

    pairs = []
    for spec in args.compare:
        parts = [p.strip() for p in spec.split(",")]
        if len(parts) != 2 or not all(parts):
            print(f"handshake analyze: --compare wants A,B, got {spec!r}", file=sys.stderr)
            return ExitCode.BAD_INPUT
        pairs.append((parts[0], parts[1]))
    out = args.out or (args.paths[0].resolve().parent / "analysis")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            data = dataset.load(args.paths, args.fmt, progress=dataset.rich_progress())
        except AnalysisInputError as exc:
            print(f"handshake analyze: {exc}", file=sys.stderr)
            return ExitCode.BAD_INPUT
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    res = report.analyse(data, tw_s=args.tw, compare=pairs)
    out.mkdir(parents=True, exist_ok=True)
    report.write_tables(res.tables, out)
    figures = {} if args.no_figures else report.write_figures(res, out, args.pdf)
    report.write_report(res, out, figures)
    (out / "summary.json").write_text(json.dumps(res.summary, indent=1), encoding="utf-8")
    if args.json:
        print(json.dumps(report.json_summary(res)))
    else:
        _print_summary(res.summary, out)
    return ExitCode.OK
