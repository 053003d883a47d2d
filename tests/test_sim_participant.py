"""The simulated participant behaves like the thesis's 15: handshakes, answers, delays."""

from __future__ import annotations

import itertools
import random

import numpy as np
import pytest
from scipy import stats

from orchestrator.simulation import population
from orchestrator.simulation.likert import QUESTIONS
from orchestrator.simulation.participant import (
    HAND_SIZE_Q0,
    ParticipantProfile,
    SimulatedParticipant,
)
from tests.sim_drive import CONTROLLERS, contact_runs, make_world, run_closed_loop

PARTICIPANTS = [f"P{i:02d}" for i in range(1, 16)]
STUDY_SEED = 2019


def test_profiles_are_drawn_deterministically_and_within_the_thesis_ranges():
    a = population.draw("P01", 1)
    assert population.draw("P01", 1) == a
    assert population.draw("P02", 1) != a
    assert population.draw("P01", 2) != a
    many = [population.draw(f"X{i}", 3) for i in range(300)]
    assert all(p.q0 == HAND_SIZE_Q0[p.hand_size] for p in many)
    assert {p.hand_size for p in many} == {1, 2, 3, 4, 5}
    assert all(0.2 <= p.reaction_s <= 0.4 for p in many)
    # a follower loop gain above 1 is bounded by the safety ceiling and the grip's maximum,
    # and the FSRs, which saturate near 60 N, below the F_h trip (f_h_trip_n: 80 N)
    assert all(0.0 < p.w_h < 1.0 and p.max_grip_n <= 80.0 for p in many)
    # the slider stops about a JND short of the preference: the chosen mean is 120 ms
    assert np.mean([p.preferred_delay_s for p in many]) == pytest.approx(0.13, abs=0.006)
    assert np.mean([p.handshake_mean_s for p in many]) == pytest.approx(2.17, abs=0.05)
    assert np.mean([p.handshakes_per_trial for p in many]) == pytest.approx(8.0, abs=0.2)


def test_an_unknown_task_is_refused():
    with pytest.raises(ValueError, match="unknown behaviour"):
        SimulatedParticipant(ParticipantProfile()).set_task("dance", 0.0)


def test_handshakes_last_about_2_2_s_and_number_about_8_per_trial():
    durations, counts = [], []
    for pid in PARTICIPANTS:
        world = make_world(pid, STUDY_SEED)
        for controller in ("C1", "C4"):
            t0 = world.clock.now()
            world.set_task("handshakes", t0, controller, planned=True)
            tr = run_closed_loop(world, controller, world.participant.wants_trial_end)
            world.set_task("idle", world.clock.now())
            runs = contact_runs(tr)  # as the analysis sees them: runs of contact = 1
            logged = [h for h in world.handshake_log() if h[0] >= t0]
            assert len(runs) == len(logged)
            for (start, end, _), (h_start, h_end) in zip(runs, logged, strict=True):
                assert h_start <= start <= h_start + 0.05  # contact follows the hand in
                assert h_end <= end <= h_end + 0.02
            durations += [end - start for start, end, _ in runs]
            counts.append(len(runs))
    assert np.mean(durations) == pytest.approx(2.2, abs=0.2)
    assert np.mean(counts) == pytest.approx(8.0, abs=0.8)
    assert min(counts) >= 2


def test_the_participant_wants_the_trial_ended_only_after_its_handshakes():
    world = make_world("P02", STUDY_SEED)
    p = world.participant
    world.set_task("handshakes", 0.0, "C2", planned=True)
    tr = run_closed_loop(world, "C2", p.wants_trial_end)
    t_end = tr.t[-1]
    assert p.handshakes_done == p.planned_handshakes
    assert t_end >= world.handshake_log()[-1][1] + 0.5
    assert not any(p.wants_trial_end(t) for t in tr.t[:-1])
    assert not tr.contact[-1]  # hand out when they say so


def study_answers(seed: int) -> dict[str, dict[str, np.ndarray]]:
    """Mean answer per participant, controller and question over a 15-trial user study."""
    out: dict[str, dict[str, list[float]]] = {c: {q: [] for q in QUESTIONS} for c in CONTROLLERS}
    for pid in PARTICIPANTS:
        participant = SimulatedParticipant(population.draw(pid, seed))
        order = [c for _ in range(3) for c in random.Random(pid).sample(list(CONTROLLERS), 5)]
        per: dict[str, list[dict[str, int]]] = {c: [] for c in CONTROLLERS}
        for c in order:
            per[c].append(participant.likert(c))
        for c, answers in per.items():
            for q in QUESTIONS:
                out[c][q].append(np.mean([a[q] for a in answers]))
    return {c: {q: np.array(v) for q, v in qs.items()} for c, qs in out.items()}


@pytest.mark.parametrize("seed", [STUDY_SEED, 7])
def test_likert_tendencies_by_controller_resemble_the_thesis(seed):
    ans = study_answers(seed)

    def p_greater(q: str, hi: str, lo: str) -> float:
        return stats.ttest_rel(ans[hi][q], ans[lo][q], alternative="greater").pvalue

    assert p_greater("Q1", "C4", "C2") < 0.01
    assert p_greater("Q2", "C4", "C2") < 0.01
    assert p_greater("Q3", "C4", "C2") < 0.01
    assert p_greater("Q3", "C5", "C2") < 0.05
    assert p_greater("Q5", "C3", "C2") < 0.01
    pairs = list(itertools.combinations(CONTROLLERS, 2))
    q4 = [stats.ttest_rel(ans[a]["Q4"], ans[b]["Q4"]).pvalue for a, b in pairs]
    assert min(q4) * len(pairs) > 0.05  # Q4 flat: nothing survives Bonferroni
    every = np.concatenate([v for qs in ans.values() for v in qs.values()])
    assert every.min() >= 1 and every.max() <= 7


def test_likert_answers_are_integers_on_the_scale_and_repeatable():
    def answers():
        p = SimulatedParticipant(population.draw("P03", 1))
        return [p.likert(c) for c in ("C1", "C2", "custom", None)]

    first = answers()
    assert answers() == first
    assert all(set(a) == set(QUESTIONS) for a in first)
    assert all(isinstance(v, int) and 1 <= v <= 7 for a in first for v in a.values())


def test_asking_questions_does_not_change_the_force_trace():
    def trace(ask: bool):
        world = make_world("P04", STUDY_SEED)
        world.set_task("handshakes", 0.0, "C4", planned=True)

        def until(t: float) -> bool:
            if ask:
                world.participant.likert("C4")
                world.participant.delay_slider(0.05)
            return t >= 10.0

        return run_closed_loop(world, "C4", until).raw

    assert trace(True) == trace(False)


def settle_delay(world, start_s=0.0, step_s=0.01, ask_every_s=0.5, max_s=120.0) -> float:
    """The delay-preference phase as the simulated operator runs it, with C1 in the loop."""
    p = world.participant
    world.set_task("handshakes", world.clock.now(), "C1")
    delay = start_s
    next_ask = world.clock.now() + ask_every_s

    def until(t: float) -> bool:
        nonlocal delay, next_ask
        if t < next_ask:
            return False
        next_ask += ask_every_s
        if p.satisfied_with_delay(delay):
            return True
        delay = min(0.5, max(0.0, round(delay + step_s * p.delay_slider(delay), 6)))
        return False

    run_closed_loop(world, "C1", until, max_s=max_s, delay_s=0.12)
    return delay


def test_delay_preference_settles_near_each_preferred_delay_and_averages_near_120_ms():
    chosen, preferred = [], []
    for pid in PARTICIPANTS:
        world = make_world(pid, STUDY_SEED)
        delay = settle_delay(world)
        prof = world.participant.profile
        assert world.participant.satisfied_with_delay(delay)
        assert delay == pytest.approx(prof.preferred_delay_s, abs=prof.delay_jnd_s)
        assert world.participant.handshakes_done >= 1  # they shook hands while choosing
        chosen.append(delay)
        preferred.append(prof.preferred_delay_s)
    assert np.mean(chosen) == pytest.approx(0.12, abs=0.025)
    assert np.std(chosen) > 0.005  # people differ


def test_the_slider_waits_until_the_delay_is_felt_then_points_towards_the_preferred_one():
    p = SimulatedParticipant(ParticipantProfile(preferred_delay_s=0.12, delay_jnd_s=0.015))
    p.set_task("handshakes", 0.0, "C1")

    def shake(seconds: float) -> None:
        t0 = p._now if p._now > 0 else 0.0
        for k in range(1, round(seconds / p.step_s) + 1):
            t = t0 + k * p.step_s
            p.step(t, 10.0, p.hand_in(t))

    assert p.delay_slider(0.0) == 0 and not p.satisfied_with_delay(0.0)  # not felt yet
    shake(10.0)
    assert all(p.delay_slider(0.0) == 1 for _ in range(50))
    assert p.delay_slider(0.4) == 0  # a new value: they need to feel it first
    shake(10.0)
    assert all(p.delay_slider(0.4) == -1 for _ in range(50))
    assert p.delay_slider(0.125) == 0 and not p.satisfied_with_delay(0.125)
    shake(10.0)
    assert p.delay_slider(0.125) == 0 and p.satisfied_with_delay(0.125)
    assert p.delay_slider(0.14) == 0
    shake(10.0)
    assert not p.satisfied_with_delay(0.14) and p.delay_slider(0.14) == -1
