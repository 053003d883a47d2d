"""The chapter-6 statistics equal an independent computation written here with numpy."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps

from orchestrator.analysis import handshakes, stats
from orchestrator.analysis.dataset import Trial
from orchestrator.analysis.readers import Response, read_responses

CONTROLLERS = ("C1", "C2", "C3", "C4", "C5")


def _responses(rng: np.random.Generator, participants: int = 9, reps: int = 3) -> list[Response]:
    effect = {"C1": 0.0, "C2": -1.2, "C3": 0.3, "C4": 1.1, "C5": 0.8}
    out = []
    for p in range(participants):
        for c in CONTROLLERS:
            for k in range(reps):
                answers = {f"Q{q}": float(np.clip(round(4 + effect[c] + rng.normal(0, 1.3)), 1, 7))
                           for q in range(1, 6)}
                out.append(Response(f"P{p:02d}", k, c, answers))
    return out


def _hand_paired_t(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    d = a - b
    n = len(d)
    t = d.mean() / (np.sqrt(np.sum((d - d.mean()) ** 2) / (n - 1)) / np.sqrt(n))
    df = n - 1
    return t, df, 2 * sps.t.sf(abs(t), df)


def test_questionnaire_equals_an_independent_computation():
    rng = np.random.default_rng(4)
    responses = _responses(rng)
    res = stats.questionnaire(responses)
    # per participant, controller, question: the mean of the repetitions
    cube = {}
    for r in responses:
        for q, v in r.answers.items():
            cube.setdefault((q, r.controller, r.participant), []).append(v)
    means = {k: sum(v) / len(v) for k, v in cube.items()}
    participants = sorted({r.participant for r in responses})
    for d in res["descriptive"]:
        vals = np.array([means[(d["question"], d["controller"], p)] for p in participants])
        assert d["M"] == pytest.approx(vals.sum() / len(vals))
        sd = np.sqrt(np.sum((vals - vals.mean()) ** 2) / (len(vals) - 1))
        assert d["SD"] == pytest.approx(sd)
    assert len(res["tests"]) == 5 * 10
    for test in res["tests"]:
        a = np.array([means[(test["question"], test["a"], p)] for p in participants])
        b = np.array([means[(test["question"], test["b"], p)] for p in participants])
        t, df, p = _hand_paired_t(a, b)
        assert test["t"] == pytest.approx(t)
        assert test["df"] == df
        assert test["p"] == pytest.approx(p)
        assert test["p_bonferroni"] == pytest.approx(min(1.0, 10 * p))
    pairs = {(t["a"], t["b"]) for t in res["tests"]}
    assert pairs == set(itertools.combinations(CONTROLLERS, 2))


def test_questionnaire_finds_the_planted_effect():
    res = stats.questionnaire(_responses(np.random.default_rng(8), participants=15))
    sig = {(t["question"], t["a"], t["b"]) for t in res["tests"] if t["p_bonferroni"] < 0.05}
    assert ("Q1", "C2", "C4") in sig
    assert ("Q1", "C1", "C3") not in sig


def _trial(participant: str, controller: str, levels: list[float]) -> handshakes.TrialHandshakes:
    f = np.concatenate([np.r_[np.full(50, v), np.zeros(20)] for v in levels])
    t = np.arange(len(f)) / 100.0
    tr = Trial(Path(f"{participant}-{controller}.csv"), "session", participant, "user_study",
               controller, 1, f, f > 0, 100.0, t=t)
    return handshakes.segment(tr)


def test_force_comparison_is_paired_when_every_participant_has_both():
    rng = np.random.default_rng(1)
    items, a_means, b_means = [], [], []
    for p in range(8):
        la, lb = rng.uniform(10, 25, 3), rng.uniform(18, 35, 3)
        items += [_trial(f"P{p}", "C2", list(la)), _trial(f"P{p}", "C3", list(lb))]
        a_means.append(la.mean())
        b_means.append(lb.mean())
    res = stats.compare_force(items, "C2", "C3")
    t, df, p = _hand_paired_t(np.array(a_means), np.array(b_means))
    assert res["test"].startswith("paired")
    assert (res["t"], res["df"], res["p"]) == pytest.approx((t, df, p))
    d = np.array(a_means) - np.array(b_means)
    assert res["effect_size"] == pytest.approx(d.mean() / d.std(ddof=1))


def test_force_comparison_falls_back_to_welch_with_unequal_participants():
    rng = np.random.default_rng(2)
    items = [_trial(f"A{p}", "C2", list(rng.uniform(10, 25, 2))) for p in range(5)]
    items += [_trial(f"B{p}", "C3", list(rng.uniform(15, 35, 2))) for p in range(7)]
    res = stats.compare_force(items, "C2", "C3")
    a = np.array([h.mean_force_n.mean() for h in items[:5]])
    b = np.array([h.mean_force_n.mean() for h in items[5:]])
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    t = (a.mean() - b.mean()) / np.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    assert res["test"].startswith("Welch")
    assert res["t"] == pytest.approx(t)
    assert res["df"] == pytest.approx(df)
    assert res["p"] == pytest.approx(2 * sps.t.sf(abs(t), df))


@pytest.mark.parametrize("p, expect", [(0.0004, "***"), (0.004, "**"), (0.04, "*"),
                                       (0.05, ""), (float("nan"), "")])
def test_significance_stars_follow_the_thesis_thresholds(p, expect):
    assert stats.stars(p) == expect


def test_responses_csv_is_read_by_header(tmp_path):
    path = tmp_path / "responses.csv"
    path.write_text("participant,trial,controller,Q1,Q2,Q3,Q4,Q5,time_utc\n"
                    "P01,3,C4,5,6,7,2,4,2026-01-01T00:00:00Z\n")
    (r,) = read_responses(path)
    assert (r.participant, r.trial, r.controller) == ("P01", 3, "C4")
    assert r.answers == {"Q1": 5, "Q2": 6, "Q3": 7, "Q4": 2, "Q5": 4}


def test_identical_paired_differences_are_reported_as_undefined_not_as_huge_t():
    rs = []
    for p, base in enumerate([2.0, 4.0, 5.0]):
        for k in range(3):  # means like 4.333.. whose differences differ by rounding noise
            a = {f"Q{q}": base + (1 if k == 0 else 0) for q in range(1, 6)}
            b = {f"Q{q}": base for q in range(1, 6)}
            rs += [Response(f"P{p}", k, "C1", a), Response(f"P{p}", k, "C2", b)]
    (test, *_) = [t for t in stats.questionnaire(rs)["tests"] if t["question"] == "Q1"]
    assert test["t"] == float("inf")
    assert np.isnan(test["p"]) and "undefined" in test["note"]
