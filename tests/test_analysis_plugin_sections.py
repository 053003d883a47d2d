"""A phase kind's own report section (here the example plug-in's, examples/force_matching)
never ends analyze with a traceback: a torn last row is dropped as in any trial file, and a
report that raises is one line naming the kind, its package and the file (exit 2), or under
--keep-going a skipped section with the reason (exit 1)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from tests.plugin_dists import EXAMPLE, ensure_example_installed, handshake

PACKAGE = "handshake-force-matching"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    """One dry run of the example protocol (this tree's plug-in first on the path)."""
    ensure_example_installed()
    root = tmp_path_factory.mktemp("fm")
    proc = handshake(["dry-run", str(EXAMPLE / "force_matching.yaml"), "--participant", "F01",
                      "--sessions", str(root), "--quiet"], pythonpath=EXAMPLE)
    assert proc.returncode == 0, proc.stderr
    return Path(proc.stdout.strip().splitlines()[-1])


@pytest.fixture()
def session(recorded, tmp_path) -> Path:
    copy = tmp_path / "F01" / recorded.name
    shutil.copytree(recorded, copy)
    return copy


def _analyze(session: Path, *extra: str):
    return handshake(["analyze", str(session), "--out", str(session.parent / "analysis"),
                      "--json", "--no-figures", *extra], pythonpath=EXAMPLE)


def _set_cell(path: Path, line: int, column: str, value: str) -> None:
    lines = path.read_text().splitlines(keepends=True)
    header = lines[0].rstrip("\n").split(",")
    cells = lines[line - 1].rstrip("\n").split(",")
    cells[header.index(column)] = value
    lines[line - 1] = ",".join(cells) + "\n"
    path.write_text("".join(lines))


def test_a_torn_last_row_of_a_plug_in_trial_is_dropped_and_its_section_reported(session):
    trial = session / "02-force_matching.csv"
    data = trial.read_bytes()
    trial.write_bytes(data[:len(data) - 40])  # cut mid-row, as a crash leaves it
    proc = _analyze(session)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert f"{trial}:" in proc.stderr and "torn last row dropped" in proc.stderr
    sections = json.loads(proc.stdout)["sections"]
    assert [s["title"] for s in sections] == ["Grip-force matching"]


def test_a_plug_in_report_that_raises_is_one_line_naming_kind_package_and_file(session):
    trial = session / "03-force_matching.csv"
    _set_cell(trial, 10, "target_n", "abc")  # the core does not read target_n; the kind does
    proc = _analyze(session)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    (line,) = [x for x in proc.stderr.splitlines() if not x.startswith("warning:")]
    assert line.startswith(f"handshake analyze: {trial}: phase kind 'force_matching' "
                           f"(package '{PACKAGE}') cannot report on this file: ValueError")
    assert "02-force_matching.csv" not in line  # the file that reads fine is not blamed
    assert line.endswith("pass --keep-going to skip the section")
    assert not (session.parent / "analysis" / "report.md").exists()


def test_keep_going_skips_a_failing_section_and_the_report_says_why(session):
    trial = session / "03-force_matching.csv"
    _set_cell(trial, 10, "target_n", "abc")
    proc = _analyze(session, "--keep-going")
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert f"skipped a report section: {trial}: phase kind 'force_matching'" in proc.stderr
    summary = json.loads(proc.stdout)
    assert "sections" not in summary
    ((skipped),) = summary["skipped_sections"]
    assert (skipped["kind"], skipped["package"], skipped["file"]) == (
        "force_matching", PACKAGE, str(trial))
    report = (session.parent / "analysis" / "report.md").read_text()
    absent = report.split("## Not in this report")[1]
    assert "phase kind 'force_matching'" in absent and "ValueError" in absent
    assert summary["handshakes"]["count"] > 0  # the rest of the analysis is there
