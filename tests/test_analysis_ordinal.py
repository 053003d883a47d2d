"""Friedman and Wilcoxon signed-rank tests with Holm's correction beside the thesis's paired
t-tests with Bonferroni's (which stay the method of the figures)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats as sps

from orchestrator.analysis import ordinal
from orchestrator.cli import main
from orchestrator.simulation.synthetic import likert_answers, write_session

CONTROLLERS = ("C1", "C2", "C3", "C4")


def _means(rng, people=9):
    out = {}
    for c, shift in zip(CONTROLLERS, (-1.5, 0.0, 0.4, 1.6), strict=True):
        out[c] = {f"P{k}": float(np.clip(round(4 + shift + rng.normal(0, 1.0)), 1, 7))
                  for k in range(1, people + 1)}
    return out


def _holm(ps: list[float]) -> list[float]:
    """Holm's step-down adjustment, written out from its definition for the test."""
    m = len(ps)
    order = sorted(range(m), key=lambda i: ps[i])
    adjusted = [0.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * ps[i]))
        adjusted[i] = running
    return adjusted


def test_friedman_matches_scipy_on_the_complete_participants():
    by_c = _means(np.random.default_rng(1))
    del by_c["C3"]["P9"]  # P9 is not complete: left out of the Friedman test
    row = ordinal.friedman("Q1", by_c)
    people = [f"P{k}" for k in range(1, 9)]
    expect = sps.friedmanchisquare(*[[by_c[c][p] for p in people] for c in CONTROLLERS])
    assert row["n"] == 8 and row["k"] == 4 and row["df"] == 3
    assert row["chi2"] == pytest.approx(expect.statistic)
    assert row["p"] == pytest.approx(expect.pvalue)


def test_wilcoxon_pairs_are_holm_corrected_within_the_question():
    by_c = _means(np.random.default_rng(2))
    rows = ordinal.wilcoxon_pairs("Q1", by_c)
    assert [(r["a"], r["b"]) for r in rows] == [("C1", "C2"), ("C1", "C3"), ("C1", "C4"),
                                                ("C2", "C3"), ("C2", "C4"), ("C3", "C4")]
    ps = []
    for r in rows:
        diff = [by_c[r["a"]][p] - by_c[r["b"]][p] for p in by_c[r["a"]]]
        if any(diff):
            ps.append(sps.wilcoxon(diff).pvalue)
            assert r["p"] == pytest.approx(ps[-1])
    got = [r["p_holm"] for r in rows if np.isfinite(r["p"])]
    assert got == pytest.approx(_holm(ps))


def test_too_few_controllers_or_identical_answers_are_said_not_tested():
    two = {"C1": {"P1": 2.0, "P2": 3.0}, "C2": {"P1": 2.0, "P2": 3.0}}
    assert "needs 3 or more controllers" in ordinal.friedman("Q1", two)["note"]
    (row,) = ordinal.wilcoxon_pairs("Q1", two)
    assert row["note"] == "every paired difference is zero" and np.isnan(row["p_holm"])


def test_analyze_reports_both_methods_and_keeps_bonferroni_t_tests_for_the_figure(tmp_path,
                                                                                   capsys):
    rng = np.random.default_rng(4)
    root = tmp_path / "s"
    for i in range(6):
        write_session(root, f"P{i + 1}", 9000.0, seed=i, controllers=CONTROLLERS,
                      repetitions=1, handshakes=(2, 3),
                      responses=likert_answers(rng, CONTROLLERS, 2, {"C1": -2.0, "C4": 2.0}))
    assert main(["analyze", str(root), "--json", "--out", str(tmp_path / "o")]) == 0
    s = json.loads(capsys.readouterr().out)
    q = s["questionnaire"]
    assert len(q["tests"]) == 5 * 6 and len(q["ordinal"]["wilcoxon"]) == 5 * 6
    assert [r["question"] for r in q["ordinal"]["friedman"]] == ["Q1", "Q2", "Q3", "Q4", "Q5"]
    assert all("p_bonferroni" in t for t in q["tests"])
    report = (tmp_path / "o" / "report.md").read_text()
    assert "### Paired t-tests, Bonferroni-corrected (the thesis's method)" in report
    assert "Friedman, and Wilcoxon signed-rank pairs with Holm's correction" in report
    assert "The t-tests above stay the method that reproduces the thesis's figures." in report
    assert (tmp_path / "o" / "tables" / "questionnaire_wilcoxon.csv").exists()
