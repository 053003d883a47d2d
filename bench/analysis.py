"""Benchmark: the whole analysis of original-rig recordings vs pandas merely loading them.

Generates 225 legacy-format files (5 controllers x 15 participants x 3 repetitions) of
16 000 rows each in a temporary folder, then times, in the same run,
  baseline: ``pandas.read_csv(f, header=None)`` of every file (the fastest pandas call that
            reads these files correctly: C engine, ',' separator, the leading space is
            absorbed by the float parser), and
  analysis: ``dataset.load`` (with the value checks) + ``report.analyse`` (segmentation,
            the handshake rules, per-trial/controller/participant statistics, the C2-vs-C3
            test) + writing the tables and report.md, on the same files. The figures
            (matplotlib) are timed apart: they do not grow with the data's size.
Target: analysis / baseline <= 1.0 (wall or CPU). ``--files`` and ``--rows`` shrink it.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from orchestrator.analysis import dataset, report
from orchestrator.analysis.synthetic import format_legacy, legacy_rows

TARGET = 1.0


def generate(root: Path, files: int, rows: int) -> list[Path]:
    """``files`` files in folders 1..5 of about ``rows`` rows each."""
    rng = np.random.default_rng(7)
    arr, _ = legacy_rows(rng, 8, rows // 8 - 1, rows // 8 - 1)  # 8 handshakes + 7 separators
    text = format_legacy(arr[:rows])
    paths = []
    for i in range(files):
        c, p, rep = i % 5 + 1, i // 15 + 1, (i // 5) % 3 + 1
        folder = root / str(c)
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"id_{p}_n{rep}.csv"
        path.write_text(text)
        paths.append(path)
    return paths


def _cpu() -> float:
    """CPU seconds of this process and of its waited-for children (pool workers)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def best_of(fns: list, repeat: int) -> list[tuple[float, float]]:
    """(wall, CPU) seconds, the fastest of ``repeat`` runs of each function, interleaved so
    that a burst of other load on the machine hits both sides alike. CPU time is the robust
    figure on a shared machine (time spent waiting for a core is not counted)."""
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
        paths = generate(root, args.files, args.rows)
        mb = sum(p.stat().st_size for p in paths) / 1e6

        def baseline() -> None:
            for p in paths:
                pd.read_csv(p, header=None)

        out = Path(tmp_out)
        holder = {}

        def analysis() -> None:
            res = report.analyse(dataset.load([root]))
            assert res.summary["handshakes"]["count"] == 8 * args.files
            report.write_tables(res.tables, out)
            report.write_report(res, out, {})
            holder["res"] = res

        baseline()  # warm the page cache for both
        (w_base, c_base), (w_ana, c_ana) = best_of([baseline, analysis], args.repeat)
        w_fig = best_of([lambda: report.write_figures(holder["res"], out)], 1)[0][0]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"{args.files} files x {args.rows} rows ({mb:.0f} MB); {os.cpu_count()} cores, "
          f"load average {load:.1f}")
    print(f"{'':28}{'wall':>9}{'CPU':>9}")
    print(f"{'pandas.read_csv load only':28}{w_base:8.3f}s{c_base:8.3f}s")
    print(f"{'whole analysis':28}{w_ana:8.3f}s{c_ana:8.3f}s")
    print(f"{'ratio analysis / pandas':28}{w_ana / w_base:8.2f}x{c_ana / c_base:8.2f}x"
          "   (target <= 1.0x)")
    print(f"figures (not in the ratio): {w_fig:.3f} s wall")
    return 0 if min(w_ana / w_base, c_ana / c_base) <= TARGET else 1


if __name__ == "__main__":
    raise SystemExit(main())
