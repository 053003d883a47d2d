"""What a report cannot show it says: a comparison that cannot be made is listed under "Not
in this report", an empty table is a CSV with its header, a blank t-test row says why, and
the force comparison agrees with the by-controller table or says why it does not."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from orchestrator.analysis import columns
from orchestrator.cli import main as handshake
from orchestrator.simulation.synthetic import likert_answers, write_session


def _sessions(root: Path, controllers=("C1", "C3"), people=("P1", "P2", "P3"),
              repetitions=2, answers=True) -> Path:
    for i, p in enumerate(people):
        rng = np.random.default_rng(i)
        write_session(root, p, 9000.0, seed=i, controllers=controllers,
                      repetitions=repetitions, handshakes=(2, 9),
                      responses=likert_answers(rng, controllers, repetitions, {})
                      if answers else None)
    return root


def _analyze(capsys, root: Path, out: Path, *extra: str) -> dict:
    capsys.readouterr()
    code = handshake(["analyze", str(root), "--out", str(out), "--no-figures", "--json",
                      *extra])
    c = capsys.readouterr()
    assert code == 0, c.err
    return json.loads(c.out)


def test_a_comparison_without_c2_is_listed_under_not_in_this_report(tmp_path, capsys):
    s = _analyze(capsys, _sessions(tmp_path / "s"), tmp_path / "o")
    assert s["force_comparison"] == []
    why = s["absent"]["force_comparison"]
    assert "no C2 among the recordings (controllers: C1, C3)" in why
    report = (tmp_path / "o" / "report.md").read_text()
    tail = report.split("## Not in this report")[1]
    assert "- Force between controllers (6.1.1): C2 vs C3, the thesis's comparison" in tail


def test_empty_tables_are_header_only_csvs(tmp_path, capsys):
    _analyze(capsys, _sessions(tmp_path / "s"), tmp_path / "o")
    folder = tmp_path / "o" / "tables"
    for name in ("skipped_sessions", "skipped_files", "dropped_rows", "flags",
                 "force_comparison"):
        text = (folder / f"{name}.csv").read_text()
        assert text.splitlines() == [",".join(columns.COLUMNS[name])], name
    for path in folder.glob("*.csv"):
        assert path.read_text().splitlines()[0] != "empty", path.name


def test_the_declared_columns_are_the_columns_tables_have_when_they_have_rows(tmp_path,
                                                                              capsys):
    root = _sessions(tmp_path / "s", controllers=("C1", "C2", "C3"))
    (tmp_path / "s" / "P3").rename(tmp_path / "P3")
    _sessions(tmp_path / "s", controllers=("C2", "C3"), people=("P4",))
    (tmp_path / "bad").mkdir()
    _analyze(capsys, root, tmp_path / "o", "--compare", "C1,C2")
    tables = json.loads((tmp_path / "o" / "tables" / "tables.json").read_text())
    checked = 0
    for name, rows in tables.items():
        declared = columns.columns(name, [])
        if rows and declared:
            keys = list(dict.fromkeys(k for r in rows for k in r))
            assert set(keys) <= set(declared), (name, set(keys) - set(declared))
            checked += 1
    assert checked >= 10


def _force(s: dict, a: str) -> tuple[float, float]:
    (c,) = s["force_comparison"]
    return c["mean_a" if c["a"] == a else "mean_b"], s["handshakes"]["by_controller"][a][
        "mean_force_n"]


@pytest.mark.parametrize("weight", ["participants", "trials"])
def test_the_force_comparison_agrees_with_the_by_controller_table(tmp_path, capsys, weight):
    # every participant has two trials of each controller: per-trial means weigh alike
    root = _sessions(tmp_path / "s", controllers=("C2", "C3"), answers=False)
    s = _analyze(capsys, root, tmp_path / "o", "--weight", weight)
    for c in ("C2", "C3"):
        here, table = _force(s, c)
        assert here == pytest.approx(table, rel=1e-12)
    report = (tmp_path / "o" / "report.md").read_text()
    assert "N in the by-controller table" not in report  # no disagreement to explain


def test_a_force_comparison_that_differs_says_why(tmp_path, capsys):
    # 2 to 9 handshakes a trial: per-handshake means do not weigh alike per participant
    root = _sessions(tmp_path / "s", controllers=("C2", "C3"), answers=False)
    s = _analyze(capsys, root, tmp_path / "o", "--weight", "handshakes")
    here, table = _force(s, "C2")
    assert abs(here - table) > 0.1
    report = (tmp_path / "o" / "report.md").read_text()
    assert "weights by handshakes over all participants together" in report
    assert f"C2 {here:.4g} N here, {table:.4g} N in the by-controller table" in report
    assert "participants contribute unequal numbers of trials, handshakes or samples" in report


def test_every_blank_paired_t_test_row_says_why(tmp_path, capsys):
    root = _sessions(tmp_path / "s", controllers=("C1", "C2", "C3"), people=("P1",))
    s = _analyze(capsys, root, tmp_path / "o")
    tests = s["questionnaire"]["tests"]
    assert tests
    for t in tests:
        if t["p"] is None:
            assert t.get("note"), t
    assert "a paired t-test needs 2 or more" in tests[0]["note"]
    with (tmp_path / "o" / "tables" / "questionnaire_tests.csv").open() as f:
        assert all(r["note"] for r in csv.DictReader(f) if not r["p"])
