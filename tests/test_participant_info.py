"""A participant-information step: the protocol's non-identifying fields are asked before
the session, checked, stored in the manifest, and refused when they look like names."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from orchestrator.cli import main as handshake
from orchestrator.protocol import validate_text
from orchestrator.spec.participant_info import InfoError, InfoField

PROTOCOL = """\
name: info
participant_info:
  - {id: age_band, label: Age band, choices: ["18-25", "26-35", "36-50", "51+"]}
  - {id: handedness, label: Handedness, choices: [left, right, both]}
  - {id: hand_length_cm, label: Hand length (cm), min: 12, max: 25}
  - {id: remarks, label: Remarks, text: true}
phases:
  - {kind: step, repeats: 1}
"""


def _write(tmp_path: Path) -> Path:
    path = tmp_path / "info.yaml"
    path.write_text(PROTOCOL)
    return path


def test_given_and_simulated_answers_are_stored_in_the_manifest(tmp_path: Path, capsys) -> None:
    code = handshake(["dry-run", str(_write(tmp_path)), "--participant", "I01", "--sessions",
                      str(tmp_path / "s"), "--quiet", "--info", "handedness=left",
                      "--info", "hand_length_cm=18.5"])
    assert code == 0
    session = Path(capsys.readouterr().out.strip().splitlines()[-1])
    info = json.loads((session / "manifest.json").read_text())["participant_info"]
    assert info["handedness"] == "left" and info["hand_length_cm"] == 18.5
    assert info["age_band"] in ("18-25", "26-35", "36-50", "51+")  # made up for the dry run
    assert set(info) == {"age_band", "handedness", "hand_length_cm", "remarks"}


@pytest.mark.parametrize("given, why", [
    ("remarks=Anna Rossi", "looks like a name or contact detail"),
    ("remarks=anna@lab.org", "looks like a name or contact detail"),
    ("hand_length_cm=90", "90 is outside 12..25"),
    ("handedness=ambi", "'ambi' is not one of left, right, both"),
    ("shoe_size=42", "--info shoe_size: the protocol asks for age_band"),
])
def test_a_refused_answer_exits_2_before_any_session(given: str, why: str, tmp_path: Path,
                                                     capsys) -> None:
    code = handshake(["dry-run", str(_write(tmp_path)), "--participant", "I02", "--sessions",
                      str(tmp_path / "s"), "--info", given])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert why in err and len(err.splitlines()) == 1
    assert not (tmp_path / "s").exists() or not list((tmp_path / "s").rglob("manifest.json"))


def test_run_without_a_terminal_names_the_missing_fields(tmp_path: Path, capsys) -> None:
    code = handshake(["run", str(_write(tmp_path)), "--participant", "I03", "--sessions",
                      str(tmp_path / "s"), "--hand", "qbsim://", "--sensors", "fsrsim://",
                      "--info", "handedness=right", "--force"])
    assert code == 2
    assert "participant information missing: age_band, hand_length_cm, remarks" in (
        capsys.readouterr().err)


def test_a_field_must_be_one_kind_and_ids_unique() -> None:
    text = PROTOCOL.replace("text: true}", "text: true, min: 1}").replace("id: handedness",
                                                                           "id: age_band")
    problems = [str(p) for p in validate_text(text, "i.yaml")]
    assert any("participant_info[3] must be one of" in p for p in problems), problems
    assert any("id 'age_band' is used twice" in p for p in problems), problems
    with pytest.raises(InfoError, match="looks like a name"):
        InfoField("x", "X", text=True).check("Jean-Luc Picard")


@pytest.mark.parametrize("value", ["Maria", "john smith", "Maria rossi", "anna-lena meyer",
                                   "Jean Luc de la Cruz", "Anna Rossi"])
def test_a_first_name_alone_or_a_lower_case_name_is_refused_as_identifying(value: str) -> None:
    with pytest.raises(InfoError, match="looks like a name.*must not identify anyone"):
        InfoField("remarks", "Remarks", text=True).check(value)


@pytest.mark.parametrize("value", ["none", "None", "OK", "glasses", "wears glasses",
                                   "no remarks", "left hand injured in 2019",
                                   "tired after the third block", "(dry run)"])
def test_ordinary_remarks_are_kept(value: str) -> None:
    assert InfoField("remarks", "Remarks", text=True).check(value) == value


def test_a_refused_answer_at_the_terminal_is_asked_again_saying_why() -> None:
    import io

    from orchestrator.operator.info_prompt import ask_missing
    from orchestrator.spec.participant_info import fields_from

    fields = fields_from([{"id": "handedness", "label": "Handedness",
                           "choices": ["left", "right", "both"]},
                          {"id": "remarks", "label": "Remarks", "text": True}])
    typed = iter(["ambi", "left", "Maria", "wears glasses"])
    asked: list[str] = []
    out = io.StringIO()
    got = ask_missing(fields, {}, ask=lambda p: asked.append(p) or next(typed), out=out)
    assert got == {"handedness": "left", "remarks": "wears glasses"}
    assert asked == ["Handedness [left / right / both]: "] * 2 + ["Remarks: "] * 2
    assert "'ambi' is not one of left, right, both; type it again (x stops)" in out.getvalue()
    assert "'Maria' looks like a name" in out.getvalue()
