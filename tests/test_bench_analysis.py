"""bench/analysis.py compares like data: every file its own content; the whole analysis as
``analyze`` runs it judged against pandas.read_csv alone in wall time (the issue's target),
the one-process CPU cost printed beside it, and the exit code the verdict it prints."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench" / "analysis.py"


def _bench_module():
    spec = importlib.util.spec_from_file_location("bench_analysis", BENCH)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_generated_file_has_its_own_content_and_the_count_it_expects(tmp_path):
    from orchestrator.analysis import dataset, report

    paths, expected = _bench_module().generate(tmp_path, 10, 2000)
    contents = {p.read_bytes() for p in paths}
    assert len(contents) == len(paths) == 10
    found = report.analyse(dataset.load([tmp_path])).summary["handshakes"]["count"]
    assert found == expected > 0


def test_the_bench_prints_both_figures_and_judges_the_wall_time_ratio():
    proc = subprocess.run([sys.executable, str(BENCH), "--files", "5", "--rows", "3000",
                           "--repeat", "1"], capture_output=True, text=True, timeout=120,
                          cwd=ROOT, check=False)
    assert proc.returncode in (0, 1), proc.stderr
    out = proc.stdout
    number = r"\s+([\d.]+)s\s+([\d.]+)s"
    base = re.search(r"pandas\.read_csv, one process" + number, out)
    run = re.search(r"whole analysis, as analyze runs it" + number + r"\s+([\d.]+)x\s+"
                    r"([\d.]+)x\s+<- judged \(wall\)", out)
    one = re.search(r"whole analysis, one process" + number + r"\s+([\d.]+)x\s+([\d.]+)x\s+"
                    r"\(the CPU cost: not judged\)", out)
    assert base and run and one, out
    said = re.search(r"target (met|NOT met): the analysis takes ([\d.]+)x the wall time", out)
    assert said and said[2] == run[3], out
    ratio = float(run[3])  # the wall ratio, as printed (rounded: the edge at 1.00 is open)
    if abs(ratio - 1.0) > 0.01:
        assert said[1] == ("met" if ratio < 1.0 else "NOT met")
    assert proc.returncode == (0 if said[1] == "met" else 1)
