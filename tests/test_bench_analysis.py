"""bench/analysis.py is a fair comparison: every file its own content, the one-process
analysis judged against one-process pandas, the parallel figure printed apart, and the exit
code the verdict it prints."""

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


def test_the_bench_prints_both_figures_and_judges_the_one_process_ratio():
    proc = subprocess.run([sys.executable, str(BENCH), "--files", "5", "--rows", "3000",
                           "--repeat", "1"], capture_output=True, text=True, timeout=120,
                          cwd=ROOT, check=False)
    assert proc.returncode in (0, 1), proc.stderr
    out = proc.stdout
    number = r"\s+([\d.]+)s\s+([\d.]+)s"
    base = re.search(r"pandas\.read_csv, one process" + number, out)
    one = re.search(r"whole analysis, one process" + number + r"\s+([\d.]+)x\s+([\d.]+)x\s+"
                    r"<- judged \(CPU\)", out)
    par = re.search(r"whole analysis, \d+ worker processes" + number + r"\s+([\d.]+)x\s+"
                    r"([\d.]+)x\s+\(not like for like: not judged\)", out)
    assert base and one and par, out
    said = re.search(r"target (met|NOT met): one-process analysis takes ([\d.]+)x the CPU", out)
    assert said and said[2] == one[4], out
    ratio = float(one[4])  # the CPU ratio, as printed (rounded: the edge at 1.00 is open)
    if abs(ratio - 1.0) > 0.01:
        assert said[1] == ("met" if ratio < 1.0 else "NOT met")
    assert proc.returncode == (0 if said[1] == "met" else 1)
