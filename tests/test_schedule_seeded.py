"""The frozen schedule: seeded levels identical for everybody, the study order in three
shuffled blocks seeded per participant, stable seeds, and a JSON round trip for resume."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from orchestrator.protocol import load_protocol, parse_text
from orchestrator.protocol.schedule import (
    Schedule,
    TrialPlan,
    build_schedule,
    participant_seed,
    pseudorandom_levels,
    study_order,
)

PROTOCOLS = Path(__file__).parent.parent / "protocols"
CONTROLLERS = ["C1", "C2", "C3", "C4", "C5"]


@pytest.fixture(scope="module")
def full_study():
    return load_protocol(PROTOCOLS / "full_study.yaml")


def test_pseudorandom_levels_are_44_distinct_in_range_and_fixed_by_the_seed():
    levels = pseudorandom_levels(44, 4000, 17000, 44)
    assert len(levels) == len(set(levels)) == 44
    assert all(4000 <= q <= 17000 for q in levels)
    assert levels == pseudorandom_levels(44, 4000, 17000, 44)
    assert levels != sorted(levels)  # an order, not a sorted grid
    assert levels != pseudorandom_levels(44, 4000, 17000, 45)


def test_pseudorandom_levels_refuse_more_levels_than_the_range_holds():
    assert sorted(pseudorandom_levels(21, 100, 120, 1)) == list(range(100, 121))
    with pytest.raises(ValueError):
        pseudorandom_levels(22, 100, 120, 1)


def test_every_participant_gets_the_same_pseudorandom_levels_in_every_repeat(full_study):
    seen = set()
    for pid in ("P01", "P02", "anna_7", "x"):
        trials = [t for t in build_schedule(full_study, pid).trials if t.kind == "pseudorandom"]
        assert len(trials) == 5 and [t.repetition for t in trials] == [1, 2, 3, 4, 5]
        assert len({t.levels for t in trials}) == 1
        seen.add(trials[0].levels)
    (phase,) = (p for p in full_study.phases if p.kind == "pseudorandom")
    assert seen == {tuple(pseudorandom_levels(44, phase.q_min, phase.q_max, phase.seed))}


def test_study_order_is_three_shuffled_blocks_of_the_five():
    order = study_order(CONTROLLERS, 3, "blocks", seed=7)
    assert len(order) == 15 and Counter(order) == {c: 3 for c in CONTROLLERS}
    blocks = [order[i:i + 5] for i in range(0, 15, 5)]
    assert all(sorted(b) == CONTROLLERS for b in blocks)
    assert order != CONTROLLERS * 3
    assert order == study_order(CONTROLLERS, 3, "blocks", seed=7)


def test_shuffled_order_mixes_blocks_and_fixed_order_repeats_the_list():
    orders = [study_order(CONTROLLERS, 3, "shuffled", seed=s) for s in range(20)]
    assert all(Counter(o) == {c: 3 for c in CONTROLLERS} for o in orders)
    not_blocks = [o for o in orders if any(sorted(o[i:i + 5]) != CONTROLLERS for i in (0, 5))]
    assert not_blocks  # some draw breaks the block structure
    assert study_order(CONTROLLERS, 3, "fixed", seed=None) == CONTROLLERS * 3
    with pytest.raises(ValueError):
        study_order(CONTROLLERS, 3, "blocks", seed=None)


def test_participant_seed_is_stable_and_differs_between_participants():
    assert participant_seed(0, "P01") == participant_seed(0, "P01")
    assert participant_seed(0, "P01") == 8847033418888791412  # sha256-derived: any machine
    assert participant_seed(0, "P01") != participant_seed(0, "P02")
    assert participant_seed(0, "P01") != participant_seed(1, "P01")
    assert 0 <= participant_seed(123, "z") < 2**63


def test_user_study_schedule_has_15_trials_each_controller_3_times_seeded_per_participant(
        full_study):
    a, b = build_schedule(full_study, "P01"), build_schedule(full_study, "P02")
    study = [t for t in a.trials if t.kind == "user_study"]
    assert len(study) == 15 and Counter(t.controller for t in study) == {c: 3 for c in CONTROLLERS}
    assert [t.repetition for t in study if t.controller == "C3"] == [1, 2, 3]
    assert a.seed == participant_seed(0, "P01") and a.seeds == {"user_study": a.seed}
    assert [t.controller for t in study] != [t.controller for t in b.trials
                                             if t.kind == "user_study"]
    assert build_schedule(full_study, "P01") == a  # frozen: the same again


def test_seed_override_replaces_the_participant_seed(full_study):
    a = build_schedule(full_study, "P01", seed_override=5)
    b = build_schedule(full_study, "P02", seed_override=5)
    assert a.seed == b.seed == 5
    assert [t.controller for t in a.trials] == [t.controller for t in b.trials]
    assert [t.controller for t in a.trials if t.kind == "user_study"] == study_order(
        CONTROLLERS, 3, "blocks", 5)


def test_full_study_indexes_are_1_based_and_every_phase_has_a_trial(full_study):
    s = build_schedule(full_study, "P01")
    assert [t.index for t in s.trials] == list(range(1, len(s.trials) + 1))
    kinds = [t.kind for t in s.trials]
    assert kinds == (["calibrate_q0"] + ["step"] * 5 + ["pseudorandom"] * 5
                     + ["delay_preference"] + ["user_study"] * 15)
    step = s.trials[1]
    assert (step.levels, step.hold_s, step.controller) == ((8000, 15000), 3.0, None)
    assert s.trials[11].controller == "C1"  # delay preference runs the follower


def test_fsr_calibration_plans_one_trial_per_run():
    s = build_schedule(load_protocol(PROTOCOLS / "fsr_calibration.yaml"), "lab")
    assert [(t.kind, t.hold_s, t.repetition) for t in s.trials] == [
        ("fsr_calibration", 20.0, r) for r in range(1, 7)]
    assert s.seed is None


def test_schedule_survives_a_json_round_trip_through_the_manifest(full_study):
    s = build_schedule(full_study, "P01")
    assert Schedule.from_json(json.loads(json.dumps(s.to_json()))) == s
    assert s.to_json()["trials"][0]["phase"] == "calibrate_q0"


@given(st.builds(TrialPlan, index=st.integers(1, 10_000), phase_name=st.text(min_size=1),
                 kind=st.sampled_from(["step", "user_study"]),
                 controller=st.none() | st.text(max_size=5),
                 levels=st.lists(st.integers(0, 19000), max_size=50).map(tuple),
                 hold_s=st.none() | st.floats(0.01, 1e4), repetition=st.integers(1, 100)))
def test_any_trial_plan_round_trips_through_json(plan):
    assert TrialPlan.from_json(json.loads(json.dumps(plan.to_json()))) == plan


def test_bad_participant_ids_are_refused(full_study):
    for bad in ("", "a b", "ü", "x" * 33, "../etc"):
        with pytest.raises(ValueError):
            build_schedule(full_study, bad)


def test_shuffled_order_uses_the_protocol_base_seed():
    p = parse_text("name: s\nphases:\n  - {kind: user_study, order: shuffled, seed: 9}\n")
    s = build_schedule(p, "P01")
    assert s.seed == participant_seed(9, "P01")
    assert [t.controller for t in s.trials] == study_order(CONTROLLERS, 3, "shuffled", s.seed)
