"""Benchmark: the whole analysis of original-rig recordings vs pandas merely loading them.

Generates 225 legacy-format files (5 controllers x 15 participants x 3 repetitions) of about
16 000 rows each in a temporary folder, every file its own seeded content (its own
handshakes, lengths and forces), then times, interleaved in the same run,
  baseline: ``pandas.read_csv(f, header=None)`` of every file, in this one process (the
            fastest pandas call that reads these files correctly: C engine, ',' separator,
            the leading space absorbed by the float parser);
  analysis, as ``handshake analyze`` runs it: ``dataset.load`` (the value checks; original-
            rig files read by worker processes when a core is idle, which ``analyze`` decides
            itself) + ``report.analyse`` (segmentation, the handshake rules, per-trial/
            controller/participant statistics, the C2-vs-C3 test) + the tables and report.md;
  analysis, one process: the same with no worker processes, for the CPU cost alone.
The figures (matplotlib) are timed apart: they do not grow with the data's size.

Target: the whole analysis, as ``analyze`` runs it, takes at most 1.0x the wall
time of ``pandas.read_csv`` alone on the same files. The one-process CPU ratio is printed
beside it, not judged: it is what the analysis costs a core, and on a busy machine (no idle
core, so no workers) it is also what the wall time comes to. ``--files``/``--rows`` shrink it.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from orchestrator.analysis import dataset, report, rules
from orchestrator.simulation.synthetic import format_legacy, legacy_rows

TARGET = 1.0


def generate(root: Path, files: int, rows: int) -> tuple[list[Path], int]:
    """``files`` files in folders 1..5 of about ``rows`` rows each, every one with its own
    seed; and the handshakes the default rules must count in them."""
    paths, expected = [], 0
    minimum = rules.Rules().min_handshake_s
    for i in range(files):
        c, p, rep = i % 5 + 1, i // 15 + 1, (i // 5) % 3 + 1
        rng = np.random.default_rng((7, i))
        n = int(rng.integers(6, 11))  # handshakes, each a separator row apart
        per = max(2, rows // n - 1)
        arr, truth = legacy_rows(rng, n, int(per * 0.8), int(per * 1.2))
        expected += sum(d >= minimum - 1e-12 for d in truth["durations_s"])
        folder = root / str(c)
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"id_{p}_n{rep}.csv"
        path.write_text(format_legacy(arr))
        paths.append(path)
    return paths, expected


def _cpu() -> float:
    """CPU seconds of this process (process_time: finer than os.times' clock ticks, which
    are 10 ms) and of its waited-for children (pool workers)."""
    t = os.times()
    return time.process_time() + t.children_user + t.children_system


def best_of(fns: list[Callable[[], None]], repeat: int) -> list[tuple[float, float]]:
    """(wall, CPU) seconds, the fastest of ``repeat`` runs of each function, interleaved so
    that a burst of other load on the machine hits every side alike."""
    best = [(float("inf"), float("inf"))] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            w0, c0 = time.perf_counter(), _cpu()
            fn()
            w, c = time.perf_counter() - w0, _cpu() - c0
            best[i] = (min(best[i][0], w), min(best[i][1], c))
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--files", type=int, default=225)
    ap.add_argument("--rows", type=int, default=16000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    import pandas as pd

    with tempfile.TemporaryDirectory() as tmp, tempfile.TemporaryDirectory() as tmp_out:
        root = Path(tmp)
        paths, expected = generate(root, args.files, args.rows)
        mb = sum(p.stat().st_size for p in paths) / 1e6
        out = Path(tmp_out)
        holder = {}

        def baseline() -> None:
            for p in paths:
                pd.read_csv(p, header=None)

        def analysis(n_workers: int | None) -> Callable[[], None]:
            def run() -> None:
                data = dataset.load([root], options=dataset.LoadOptions(workers=n_workers))
                res = report.analyse(data)
                assert res.summary["handshakes"]["count"] == expected
                report.write_tables(res.tables, out)
                report.write_report(res, out, {})
                holder["res"] = res
            return run

        baseline()  # warm the page cache for every side
        (w_base, c_base), (w_run, c_run), (w_one, c_one) = best_of(
            [baseline, analysis(None), analysis(1)], args.repeat)
        w_fig = best_of([lambda: report.write_figures(holder["res"], out)], 1)[0][0]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    ratio = w_run / w_base
    print(f"{args.files} files x ~{args.rows} rows ({mb:.0f} MB), each its own content; "
          f"{os.cpu_count()} cores, load average {load:.1f}; best of {args.repeat}")
    print(f"{'':40}{'wall':>9}{'CPU':>9}{'wall/pd':>9}{'CPU/pd':>9}")
    print(f"{'pandas.read_csv, one process':40}{w_base:8.3f}s{c_base:8.3f}s")
    print(f"{'whole analysis, as analyze runs it':40}{w_run:8.3f}s{c_run:8.3f}s"
          f"{ratio:8.2f}x{c_run / c_base:8.2f}x   <- judged (wall), target <= {TARGET:g}x")
    print(f"{'whole analysis, one process':40}{w_one:8.3f}s{c_one:8.3f}s"
          f"{w_one / w_base:8.2f}x{c_one / c_base:8.2f}x   (the CPU cost: not judged)")
    print(f"figures (not in the ratios): {w_fig:.3f} s wall")
    met = ratio <= TARGET
    print(f"target {'met' if met else 'NOT met'}: the analysis takes {ratio:.2f}x the wall time "
          "of pandas.read_csv loading the same files")
    return 0 if met else 1


if __name__ == "__main__":
    raise SystemExit(main())
