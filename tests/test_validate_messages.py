"""validate's messages: no Python exception quoted for a controller its type cannot build, one
cause one error, a did-you-mean for a misspelled kind, a tab named as a tab at its own line,
and a duplicate question id's hint from the protocol's own ids."""

from __future__ import annotations

from pathlib import Path

from orchestrator.protocol import validate_text
from tests.plugin_dists import handshake, make_dist

TYPE = '''
from orchestrator.control.controllers import Controller, ControllerType

def _build(name, params):
    return Controller(name, float(params["w"]), float(params["f_sat_n"]))

TYPE = ControllerType(name="saturating", description="a plug-in type",
                      properties={"w": {"description": "weight, untyped"}}, build=_build)
'''


def _problems(text: str) -> list[str]:
    return [str(p) for p in validate_text(text, "p.yaml")]


def test_a_controller_its_type_cannot_build_is_explained_without_a_python_exception(
        tmp_path: Path) -> None:
    site = make_dist(tmp_path / "site", "sat-lab",
                     {"handshake.controllers": {"saturating": "sat_type:TYPE"}},
                     {"sat_type.py": TYPE})
    for params, said in (("w: 0.5", "it needs 'f_sat_n', which is not given"),
                         ("w: abc", "w: 'abc'")):
        protocol = tmp_path / "p.yaml"
        protocol.write_text(f"name: x\ncontrollers:\n  S: {{type: saturating, {params}}}\n"
                            "phases:\n  - {kind: user_study, controllers: [S], repetitions: 1}\n")
        proc = handshake(["validate", str(protocol)], pythonpath=site)
        assert proc.returncode == 2, proc.stdout
        line = proc.stderr.strip()
        assert "KeyError" not in line and "could not convert" not in line, line
        assert said in line and "package 'sat-lab'" in line and "w (any value)" in line, line


def test_one_cause_gives_one_error() -> None:
    bad_w = ("name: x\ncontrollers:\n  X: {w: abc, F_int: 3}\nphases:\n"
             "  - {kind: user_study, controllers: [X], repetitions: 1}\n")
    assert len(_problems(bad_w)) == 1, _problems(bad_w)
    bad_q_min = "name: x\nphases:\n  - {kind: pseudorandom, seed: 1, q_min: 25000}\n"
    assert len(_problems(bad_q_min)) == 1, _problems(bad_q_min)


def test_a_misspelled_kind_gets_a_did_you_mean() -> None:
    problems = _problems("name: x\nphases:\n  - kind: user_stduy\n")
    assert len(problems) == 1 and "did you mean 'user_study'?" in problems[0], problems


def test_a_tab_is_named_as_a_tab_at_its_own_line() -> None:
    for text, where in (("name: x\nphases:\n  - kind: step\n    hold_s: 3\n\trepeats: 2\n",
                         "p.yaml:5:1:"),
                        ("name: x\nphases:\n  - kind: step\n    hold_s:\t3\n", "p.yaml:4:12:")):
        problems = _problems(text)
        assert len(problems) == 1 and problems[0].startswith(where), problems
        assert "a tab character" in problems[0], problems


def test_a_duplicate_question_id_hint_names_the_ids_taken() -> None:
    text = ("name: x\nphases:\n  - kind: user_study\n    scale: 5\n    questions:\n"
            "      - {id: grip, text: a, low: l, high: h}\n"
            "      - {id: grip, text: b, low: l, high: h}\n")
    problems = _problems(text)
    assert len(problems) == 1 and problems[0].startswith("p.yaml:7:14:"), problems
    assert "(taken: grip)" in problems[0] and "Q1..Q5" not in problems[0]
