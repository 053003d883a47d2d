"""docs/scripting.md's worked example runs as printed: the script, taken from the page, dry-
runs five simulated participants through the public API, analyses them and prints a table
whose rows agree with the analysis of the same sessions by `handshake analyze`."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

from tests.plugin_dists import ROOT, handshake

DOC = ROOT / "docs" / "scripting.md"


def _script() -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) == 1, "docs/scripting.md has one worked script"
    return blocks[0]


def test_the_script_imports_only_the_public_api() -> None:
    tree = ast.parse(_script())
    modules = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)} | {
        a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert {m for m in modules if m and m.startswith("orchestrator")} == {"orchestrator.scripting"}


def test_the_worked_example_runs_and_prints_the_table_of_five_participants(
    tmp_path: Path
) -> None:
    script = tmp_path / "five_participants.py"
    script.write_text(_script())
    proc = subprocess.run([sys.executable, str(script), str(tmp_path / "scripted")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert [ln.split(":")[0] for ln in lines[:5]] == [f"S{k:02d}" for k in range(1, 6)]
    assert all("completed" in ln for ln in lines[:5])
    header, *rows = lines[5:]
    assert header.split() == ["controller", "participants", "handshakes", "mean", "F_h",
                              "(N)", "Q1", "mean"]
    table = {r.split()[0]: r.split()[1:] for r in rows}
    assert sorted(table) == ["C1", "C3"]
    assert all(r[0] == "5" for r in table.values())
    printed = DOC.read_text().split("$ python five_participants.py scripted\n")[1]
    assert printed.split("```")[0].splitlines()[5:] == lines[5:]  # the page shows this run
    # the same sessions through the command line: the same counts and forces
    out = tmp_path / "analysis"
    cli = handshake(["analyze", str(tmp_path / "scripted" / "sessions"), "--out", str(out),
                     "--json", "--no-figures"])
    assert cli.returncode == 0, cli.stderr
    import csv

    by_controller = {r["controller"]: r for r in csv.DictReader(
        (out / "tables" / "handshakes_by_controller.csv").open())}
    for name, (_n, count, force, _q1) in table.items():
        assert by_controller[name]["count"] == count
        assert abs(float(by_controller[name]["mean_force_n"]) - float(force)) < 0.05
    assert json.loads(cli.stdout.splitlines()[-1])
