"""Limits are checked as they take effect, not as written: a default that applies is checked
like a written value, and a limit that makes a phase impossible (a q0 or a level above
safety.q_max, a level the rate limit cannot reach within its hold) is refused at
file:line:col."""

from __future__ import annotations

from orchestrator.protocol import validate_text


def _problems(text: str) -> list[str]:
    return [str(p) for p in validate_text(text, "p.yaml")]


def test_the_default_q0_table_is_checked_against_q_max_when_it_is_not_written() -> None:
    text = ("name: x\nsafety: {q_max: 5000}\nphases:\n"
            "  - {kind: calibrate_q0, mode: hand_size, hand_size: 3, q_limit: 5000}\n")
    problems = _problems(text)
    assert len(problems) == 1, problems
    assert problems[0].startswith("p.yaml:4:32:")
    assert "hand size 3 gives q0 10000" in problems[0] and "above safety.q_max" in problems[0]
    written = text.replace("safety: {q_max: 5000}", "safety: {q_max: 5000}\ncalibration:\n"
                           "  q0_by_hand_size: {1: 4000, 2: 4500, 3: 5000}")
    assert _problems(written) == []


def test_a_step_level_above_q_max_is_refused_when_it_is_the_default() -> None:
    problems = _problems("name: x\nsafety: {q_max: 12000}\nphases:\n  - kind: step\n")
    assert len(problems) == 1, problems
    assert problems[0].startswith("p.yaml:4:11:")
    assert "levels is [8000, 15000] by default, above safety.q_max 12000" in problems[0]


def test_a_rate_limit_too_low_to_reach_a_level_within_its_hold_is_refused() -> None:
    problems = _problems("name: x\nsafety: {rate_limit_ticks_per_s: 1}\nphases:\n"
                         "  - kind: step\n    hold_s: 3\n")
    assert len(problems) == 1, problems
    assert problems[0].startswith("p.yaml:5:13:")
    assert "level 8000 cannot be reached within its 3 s hold" in problems[0]
    assert "at least 2667 ticks/s" in problems[0]


def test_a_pseudorandom_order_whose_jumps_outrun_the_rate_limit_is_refused() -> None:
    problems = _problems("name: x\nsafety: {rate_limit_ticks_per_s: 2000}\nphases:\n"
                         "  - {kind: pseudorandom, seed: 3, hold_s: 1}\n")
    assert len(problems) == 1 and "cannot be reached within its 1 s hold" in problems[0]
    assert _problems("name: x\nphases:\n  - {kind: pseudorandom, seed: 3, hold_s: 1}\n") == []


def test_a_rate_limit_too_low_to_reach_q0_within_a_user_study_trial_is_refused() -> None:
    text = ("name: x\nsafety: {rate_limit_ticks_per_s: 1}\nphases:\n"
            "  - kind: user_study\n    max_trial_s: 60\n")
    problems = _problems(text)
    assert len(problems) == 1 and problems[0].startswith("p.yaml:5:18:"), problems
    assert "needs 8500.0 s to close to q0 8500" in problems[0]
    assert "at least 142 ticks/s" in problems[0]
