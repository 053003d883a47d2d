"""The order-effect model finds a drift over positions and a carry-over from the previous
controller when they are planted in data from a Williams design, and finds neither in data
without them; with too little data it says "not estimable" instead of a number."""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.study import order_effect
from orchestrator.study.design import participant_orders

CONTROLLERS = ["C1", "C2", "C3", "C4", "C5"]
EFFECT = {"C1": 4.0, "C2": 3.0, "C3": 5.0, "C4": 4.5, "C5": 3.5}


def _rows(drift: float = 0.0, carry: float = 0.0, n: int = 10, seed: int = 1):
    rng = np.random.default_rng(seed)
    ids = [f"P{i:02d}" for i in range(1, n + 1)]
    orders = participant_orders("williams", CONTROLLERS, 3, ids)
    schedules = {p: [(i + 2, c) for i, c in enumerate(o)] for p, o in orders.items()}
    answers, force = {}, {}
    for p, seq in schedules.items():
        person = rng.normal(0, 0.5)
        prev = None
        for pos, (index, c) in enumerate(seq, start=1):
            y = EFFECT[c] + person + drift * pos + (carry if prev == "C3" else 0.0)
            answers[(p, index)] = {"Q1": y + rng.normal(0, 0.4)}
            force[(p, index)] = 20 + 2 * EFFECT[c] + rng.normal(0, 1.0)
            prev = c
    return order_effect.trial_rows(schedules, answers, force)


def _result(rows, outcome="Q1"):
    return {r["outcome"]: r for r in order_effect.analyse(rows, ["Q1", "F_h"])}[outcome]


def test_a_planted_drift_over_positions_is_found_with_its_slope():
    r = _result(_rows(drift=0.1))
    assert r["position_p"] < 1e-3
    assert r["position_slope"] == pytest.approx(0.1, abs=0.03)
    assert r["previous_p"] > 0.01


def test_a_planted_carry_over_from_the_previous_controller_is_found():
    r = _result(_rows(carry=1.0))
    assert r["previous_p"] < 1e-3 and r["previous_df"] == 4
    assert r["position_p"] > 0.01


def test_no_planted_effect_gives_no_small_p_values():
    for outcome in ("Q1", "F_h"):
        r = _result(_rows(), outcome)
        assert r["position_p"] > 0.01 and r["previous_p"] > 0.01
        assert r["controller_p"] < 1e-6  # the controllers differ, and the model sees it
        assert r["n_participants"] == 10 and r["n_trials"] == 140  # 14 with a predecessor


def test_too_few_participants_is_not_estimable():
    r = _result(_rows(n=1))
    assert r["note"].startswith("not estimable") and "position_p" not in r
