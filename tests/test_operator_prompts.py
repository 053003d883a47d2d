"""The questionnaire state machine and the pre-run checklist, driven as the operator would."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from orchestrator.operator.checklist import DEFAULT_ITEMS, Checklist
from orchestrator.operator.prompts import DEFAULT_QUESTIONS, Question, Questionnaire


def test_default_questions_are_the_thesis_items_with_their_scale_labels():
    assert [q.id for q in DEFAULT_QUESTIONS] == ["Q1", "Q2", "Q3", "Q4", "Q5"]
    q4 = DEFAULT_QUESTIONS[3]
    assert (q4.low, q4.high) == ("I was the leader", "the robot was the leader")
    text = Questionnaire().text()
    assert "Q1 (1/5): Quality of the handshake" in text
    assert "1 = very poor" in text and "7 = very good" in text


def test_answers_fill_in_order_and_confirm_completes():
    q = Questionnaire()
    for k in (5, 3, 7, 1, 4):
        assert q.answer(k)
    assert q.awaiting_confirm and not q.complete
    assert "Q3=7" in q.text()
    assert q.confirm()
    assert q.complete
    assert q.as_dict() == {"Q1": 5, "Q2": 3, "Q3": 7, "Q4": 1, "Q5": 4}


def test_correct_goes_back_one_and_clears_that_answer():
    q = Questionnaire()
    q.answer(2)
    q.answer(6)
    assert q.correct()
    assert q.answers == (2, None, None, None, None)
    assert q.current.id == "Q2"
    q.answer(4)
    assert q.answers[:2] == (2, 4)


def test_correct_after_the_last_answer_reopens_the_last_question():
    q = Questionnaire()
    for k in (1, 2, 3, 4, 5):
        q.answer(k)
    q.correct()
    assert not q.awaiting_confirm
    assert q.current.id == "Q5"
    assert not q.confirm()
    assert "1 question(s) still to answer" in q.message


def test_confirm_refused_until_every_question_is_answered():
    q = Questionnaire()
    q.answer(3)
    assert not q.confirm()
    assert not q.complete
    assert "4 question(s)" in q.message


def test_nothing_changes_after_confirm():
    q = Questionnaire([Question("A", "a", "lo", "hi")], scale=5)
    q.answer(5)
    q.confirm()
    assert not q.answer(1)
    assert not q.correct()
    assert q.answers == (5,)
    assert q.keys() == ()


@example("²")  # isdigit() is true for it, int() raises: it used to crash the loop
@example("３")  # a full-width digit: int() takes it, but it is no key of the scale
@given(st.one_of(st.integers(), st.text(max_size=3), st.none(), st.booleans(), st.floats()))
def test_invalid_answers_are_ignored_with_a_message(k):
    q = Questionnaire()
    accepted = q.answer(k)
    valid = (not isinstance(k, bool) and isinstance(k, int) and 1 <= k <= 7) or (
        isinstance(k, str) and k.strip().isascii() and k.strip().isdigit()
        and 1 <= int(k.strip()) <= 7
    )
    assert accepted == valid
    if not valid:
        assert q.answers == (None,) * 5 and q.index == 0
        assert q.message


def test_correct_at_the_start_is_refused():
    q = Questionnaire()
    assert not q.correct()
    assert q.message == "nothing to correct"


def test_keys_follow_the_state():
    q = Questionnaire()
    assert dict(q.keys()) == {"1-7": "answer"}
    q.answer(1)
    assert dict(q.keys()) == {"1-7": "answer", "Bksp": "correct"}
    for k in (1, 1, 1, 1):
        q.answer(k)
    assert dict(q.keys()) == {"Bksp": "correct", "Enter/c": "confirm"}


def test_questions_from_protocol_mappings():
    q = Questionnaire([{"id": "Q9", "text": "Warmth", "low": "cold", "high": "warm"}], scale=5)
    assert q.text().endswith("1 = cold … 5 = warm")
    assert not q.answer(6)


class _Ticking:
    """A UTC source that moves one second per call."""

    def __init__(self) -> None:
        self.t = datetime(2026, 1, 2, 3, 4, 5, tzinfo=UTC)

    def __call__(self) -> datetime:
        self.t += timedelta(seconds=1)
        return self.t


def test_checklist_confirms_in_order_and_records_utc_times():
    c = Checklist(utc_now=_Ticking())
    assert not c.all_confirmed
    assert c.current.id == "consent"
    c.confirm()
    c.confirm("calibration")
    assert [i.id for i in c.pending] == ["emergency_button", "hand_in_place"]
    c.confirm()
    c.confirm(2)
    assert c.all_confirmed
    items = c.as_manifest()["items"]
    assert [i["id"] for i in items] == [i.id for i in DEFAULT_ITEMS]
    assert [i["confirmed_utc"][-14:-6] for i in items] == [
        "03:04:06",
        "03:04:08",
        "03:04:09",
        "03:04:07",
    ]
    assert c.as_manifest()["skipped"] is None


def test_checklist_keeps_the_first_confirmation_time():
    c = Checklist(utc_now=_Ticking())
    c.confirm("consent")
    first = c.as_manifest()["items"][0]["confirmed_utc"]
    c.confirm("consent")
    assert c.as_manifest()["items"][0]["confirmed_utc"] == first


def test_checklist_rejects_unknown_items_and_confirming_past_the_end():
    c = Checklist()
    with pytest.raises(ValueError, match="no checklist item"):
        c.confirm("coffee")
    with pytest.raises(ValueError, match="no index 9"):
        c.confirm(9)
    for _ in DEFAULT_ITEMS:
        c.confirm()
    with pytest.raises(ValueError, match="already confirmed"):
        c.confirm()


def test_skipped_checklist_counts_as_confirmed_and_says_so_in_the_manifest():
    c = Checklist()
    c.skip()
    assert c.all_confirmed
    manifest = c.as_manifest()
    assert manifest["skipped"].startswith("--skip-checklist")
    assert all(item["confirmed_utc"] is None for item in manifest["items"])
