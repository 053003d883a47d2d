"""How problems are reported: all of them, sorted, one per line, at the right line and column;
duplicate keys caught; YAML conveniences (anchors, merge keys) still work; hostile YAML is
refused quickly instead of exhausting the machine."""

from __future__ import annotations

import time

import pytest

from orchestrator.protocol import (
    Problem,
    ProtocolError,
    load_protocol,
    parse_text,
    validate_text,
)

MANY_FAULTS = """\
name: Bad Name
phases:
  - kind: step
    hold_s: 0
    levels: [8000, 20000]
  - kind: pseudorandom
  - kind: user_study
    controllers: [C1, C7]
    colour: red
safety:
  q_max: 19000
  q_max: 18000
"""


def test_every_problem_is_reported_in_one_pass_sorted_by_position():
    problems = validate_text(MANY_FAULTS, "many.yaml")
    where = [(p.line, p.col) for p in problems]
    assert where == sorted(where)
    expected = {
        (1, 7): "name",
        (4, 13): "hold_s is 0",
        (5, 20): "levels[1] is 20000",
        (6, 5): "has no seed",
        (8, 23): "'C7', which is not defined",
        (9, 5): "unknown key 'colour'",
        (12, 3): "duplicate key 'q_max'",
    }
    assert len(problems) == len(expected), "\n".join(map(str, problems))
    for p in problems:
        assert expected[(p.line, p.col)] in p.message, p


def test_problem_prints_as_file_line_col_what_and_what_is_allowed():
    p = validate_text("name: x\nphases: []\n", "a/b.yaml")[0]
    assert str(p) == f"a/b.yaml:2:9: {p.message}"
    assert p.message == "phases is empty or too short; allowed: at least 1 item(s)"


def test_protocol_error_carries_the_problems_and_prints_them_one_per_line():
    with pytest.raises(ProtocolError) as exc:
        parse_text(MANY_FAULTS, "many.yaml")
    assert all(isinstance(p, Problem) for p in exc.value.problems)
    assert str(exc.value).splitlines() == [str(p) for p in exc.value.problems]


def test_duplicate_keys_are_caught_where_pyyaml_would_keep_the_last():
    text = "name: x\nphases:\n  - kind: step\n    repeats: 5\n    repeats: 1\n"
    (p,) = validate_text(text, "d.yaml")
    assert (p.line, p.col) == (5, 5) and "first on line 4" in p.message


def test_anchors_and_merge_keys_work_and_an_override_is_not_a_duplicate():
    text = (
        "name: x\n"
        "phases:\n"
        "  - &hold {kind: step, hold_s: 2.0, repeats: 2}\n"
        "  - <<: *hold\n"
        "    name: step_again\n"
        "    hold_s: 4.0\n"
    )
    p = parse_text(text)
    assert [(ph.name, ph.hold_s, ph.repeats) for ph in p.phases] == [("step", 2.0, 2),
                                                                      ("step_again", 4.0, 2)]


def test_a_missing_or_unreadable_file_is_a_protocol_error(tmp_path):
    with pytest.raises(ProtocolError) as exc:
        load_protocol(tmp_path / "nope.yaml")
    (p,) = exc.value.problems
    assert (p.line, p.col) == (1, 1) and "cannot read the file" in p.message


def test_alias_bombs_and_deep_nesting_are_refused_quickly():
    bomb = "name: x\na: &a [1, 1, 1, 1, 1, 1, 1, 1, 1]\n"
    for i in range(1, 12):  # 9**12 elements if expanded
        bomb += f"{chr(97 + i)}: &{chr(97 + i)} [{', '.join(['*' + chr(96 + i)] * 9)}]\n"
    bomb += "phases: [{kind: step}]\n"
    deep = "name: x\nphases: " + "[" * 5000 + "]" * 5000 + "\n"
    start = time.perf_counter()
    assert any("unknown key 'a'" in p.message for p in validate_text(bomb, "bomb.yaml"))
    assert validate_text(deep, "deep.yaml")
    assert time.perf_counter() - start < 5.0


def test_huge_integers_and_non_finite_numbers_are_problems_not_crashes():
    huge = "name: x\nrate_hz: 1" + "0" * 5000 + "\nphases: [{kind: step}]\n"
    assert validate_text(huge, "h.yaml")
    (p,) = validate_text("name: x\nrate_hz: .inf\nphases: [{kind: step}]\n", "i.yaml")
    assert (p.line, p.col) == (2, 10) and "not a finite number" in p.message


def test_the_position_of_a_missing_key_is_the_mapping_that_lacks_it():
    (p,) = validate_text("name: x\nphases:\n  - repeats: 2\n", "m.yaml")
    assert (p.line, p.col) == (3, 5) and "lacks the key 'kind'" in p.message


def test_an_unknown_key_suggests_the_nearest_allowed_one():
    (p,) = validate_text("name: x\nphases: [{kind: step, hold: 3}]\n", "t.yaml")
    assert "unknown key 'hold' in phases[0] (did you mean 'hold_s'?)" in p.message


def test_validate_exits_2_for_a_missing_file(tmp_path, capsys):
    from orchestrator.cli import main

    assert main(["validate", str(tmp_path / "missing.yaml")]) == 2
    assert f"{tmp_path / 'missing.yaml'}:1:1: cannot read the file" in capsys.readouterr().err
