"""Questionnaires are data: any number of questions, any ids, any scale from 2 to 11 points,
in validate, the dry run (the simulated participant answers on the protocol's scale),
responses-<phase>.csv (one column per id) and the panel's keys."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from orchestrator.cli import main as handshake
from orchestrator.operator.prompts import Questionnaire
from orchestrator.protocol import validate_text
from orchestrator.spec.questions import Question


def _protocol(ids: list[str], scale: int) -> str:
    items = "\n".join(f"      - {{id: {i}, text: 'How {i}?', low: not, high: very}}" for i in ids)
    return (f"name: q{len(ids)}x{scale}\nphases:\n  - {{kind: calibrate_q0, mode: hand_size, "
            f"hand_size: 2}}\n  - kind: user_study\n    controllers: [C2, C4]\n"
            f"    repetitions: 1\n    order: fixed\n    max_trial_s: 20\n    scale: {scale}\n"
            f"    questions:\n{items}\n")


@pytest.mark.parametrize("ids, scale", [(["comfort", "natural", "trust"], 5),
                                        (["A1", "A2", "A3", "A4", "A5", "A6"], 9),
                                        (["Q1", "Q2"], 11)])
def test_a_custom_questionnaire_runs_end_to_end(ids: list[str], scale: int, tmp_path: Path,
                                                capsys) -> None:
    path = tmp_path / "q.yaml"
    path.write_text(_protocol(ids, scale))
    assert handshake(["validate", str(path)]) == 0
    code = handshake(["dry-run", str(path), "--participant", "QS1", "--sessions",
                      str(tmp_path / "s"), "--quiet"])
    assert code == 0, capsys.readouterr().err
    session = Path(capsys.readouterr().out.strip().splitlines()[-1])
    with (session / "responses-user_study.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["participant", "trial", "controller", *ids, "time_utc"]
    assert [r["controller"] for r in rows] == ["C2", "C4"]
    answers = [int(r[i]) for r in rows for i in ids]
    assert all(1 <= a <= scale for a in answers)
    journal = [json.loads(x) for x in (session / "journal.jsonl").read_text().splitlines()]
    corrected = [e for e in journal if e["event"] == "answer_corrected"]
    assert len(corrected) == 1 and corrected[0]["question"] == ids[1]
    # and the analysis reads the protocol's own questions
    assert handshake(["analyze", str(session), "--out", str(tmp_path / "a"), "--json",
                      "--no-figures"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    described = {row["question"] for row in summary["questionnaire"]["descriptive"]}
    assert described == set(ids)


def test_a_question_id_that_is_not_a_column_name_is_refused_at_its_line() -> None:
    text = _protocol(["ok", "trial"], 7).replace("{id: ok,", "{id: '2 words',")
    problems = [str(p) for p in validate_text(text, "q.yaml")]
    assert any(p.startswith("q.yaml:11:14:") and "text matching" in p for p in problems), problems
    assert any(p.startswith("q.yaml:12:14:")
               and "'trial' is a column the responses file already has" in p
               for p in problems), problems


def test_two_digit_answers_on_an_11_point_scale() -> None:
    q = Questionnaire([Question("A", "a", "lo", "hi"), Question("B", "b", "lo", "hi"),
                       Question("C", "c", "lo", "hi")], scale=11)
    assert q.answer(1) and q.index == 0 and q.pending == 1  # 1 may begin 10 or 11
    assert q.answer(1) and q.answers[0] == 11
    assert q.answer(1) and q.confirm() and q.answers[1] == 1  # Enter after a lone 1
    assert q.answer(7) and q.answers[2] == 7  # 7 cannot begin a two-digit answer
    assert not q.answer(1, whole=True)  # all answered
    assert q.confirm() and q.complete and q.as_dict() == {"A": 11, "B": 1, "C": 7}
    assert dict(Questionnaire(scale=11).keys()) == {"0-9 (1 then Enter = 1)": "answer"}
