"""The force-matching report: per target shown, the error while it was held (mean, SD) and
the time to settle, read from the trial files' ``target_n``, ``error_n`` and ``matched``."""

from __future__ import annotations

import csv
import math
import statistics
from collections.abc import Sequence

from orchestrator.api import Cell, ReportSection, Trial

Row = dict[str, Cell | None]


def report(trials: Sequence[Trial]) -> list[ReportSection]:
    """One section: a table per target and a table of every target shown."""
    rows = [r for trial in trials for r in target_rows(trial)]
    if not rows:
        return []
    by_target: dict[float, list[Row]] = {}
    for r in rows:
        by_target.setdefault(float(r["target_n"] or 0.0), []).append(r)
    table: list[Row] = []
    for target in sorted(by_target):
        rs = by_target[target]
        settled = _numbers(rs, "settle_s")
        table.append({
            "target_n": target, "n": len(rs), "matched": len(settled),
            "mean_error_n": _mean(_numbers(rs, "mean_error_n")),
            "sd_error_n": _mean(_numbers(rs, "sd_error_n")), "mean_settle_s": _mean(settled),
        })
    lines = (f"{len(rows)} targets in {len(trials)} trials; the error is F_h - target while "
             "the target was held (mean of the per-target means and SDs); time to settle is "
             "from the target's onset to the start of the hold that matched it.",)
    return [ReportSection("Grip-force matching", lines,
                          {"force_matching_by_target": table, "force_matching_targets": rows})]


def _numbers(rows: list[Row], key: str) -> list[float]:
    return [float(v) for r in rows if isinstance(v := r[key], int | float)]


def _mean(xs: list[float]) -> float | None:
    return round(statistics.fmean(xs), 4) if xs else None


def target_rows(trial: Trial) -> list[Row]:
    """One row per shown target of a trial file: its held error and time to settle."""
    with open(trial.path, newline="", encoding="utf-8") as f:
        # a row cut short (a torn last row after a crash) lacks fields: csv fills them with
        # None; the core's reader drops such a row too, so the rows here are the rows it read
        table = [r for r in csv.DictReader(f) if None not in r.values() and None not in r]
    out: list[Row] = []
    start = 0
    for i in range(1, len(table) + 1):
        if i < len(table) and table[i]["target_n"] == table[start]["target_n"]:
            continue
        seg, start = table[start:i], i
        target = float(seg[0]["target_n"])
        if target <= 0 or math.isnan(target):
            continue
        t = [float(r["t"]) for r in seg]
        held = 0  # the last run of matched rows: the hold that ended the target, if any
        while held < len(seg) and seg[-1 - held]["matched"] == "1":
            held += 1
        errors = [float(r["error_n"]) for r in seg[len(seg) - held:]]
        settle = t[len(seg) - held] - t[0] if held > 1 else None
        out.append({"participant": trial.participant, "trial": trial.index,
                    "target_n": target, "settle_s": None if settle is None else round(settle, 3),
                    "mean_error_n": round(statistics.fmean(errors), 4) if errors else None,
                    "sd_error_n": round(statistics.pstdev(errors), 4) if len(errors) > 1
                    else (0.0 if errors else None),
                    "held_s": round(t[-1] - t[len(seg) - held], 3) if held > 1 else 0.0})
    return out
