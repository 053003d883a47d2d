"""A kind's roles are declared once and checked when it registers: a declaration its spec
cannot meet, an entry point named differently from its object, or a plug-in that needs a newer
API is refused with one line naming the package; and ``study`` reads the declarations, so a
plug-in questionnaire kind beside a user study neither counts as a second study nor breaks
``study init``."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.plugin_dists import ROOT, handshake, make_dist

SURVEY = (ROOT / "tests" / "data" / "plugins" / "grip_survey.py").read_text()
STEP = str(ROOT / "protocols" / "step.yaml")


REFUSED = {
    "a questionnaire without scale": (
        SURVEY.replace('    scale: Annotated[int, api.Param("answers 1..scale", minimum=2, '
                       'maximum=11)] = 5\n', ""),
        "grip_survey", "declares the questionnaire role but its spec has no 'scale' field"),
    "a questionnaire whose questions are text": (
        SURVEY.replace("questions: Annotated[tuple[api.Question, ...], api.Param(min_items=1)]"
                       " = (\n        api.Question(\"G1\", \"How firm was the grip?\", "
                       "\"very soft\", \"very firm\"),)",
                       'questions: Annotated[str, api.Param()] = "G1"'),
        "grip_survey", "its spec's 'questions' is str; allowed: questions: tuple[Question, ...]"),
    "conditions without controllers": (
        SURVEY.replace("roles = api.Roles(questionnaire=True",
                       "roles = api.Roles(conditions=True, questionnaire=True"),
        "grip_survey", "declares the conditions role but its spec has no 'controllers' field"),
    "an entry point named unlike its kind": (SURVEY, "gripsurvey",
                                             "names an object called 'grip_survey'"),
    "a parameter with an empty range": (
        SURVEY.replace("minimum=2, maximum=11)] = 5", "minimum=12, maximum=11)] = 5"),
        "grip_survey", "parameter 'scale' declares an empty range (minimum=12, maximum=11)"),
    "a default its own range refuses": (
        SURVEY.replace("minimum=2, maximum=11)] = 5", "minimum=2, maximum=11)] = 1"),
        "grip_survey", "the default of 'scale' (1) breaks its own declaration"),
    "a kind that needs a newer API": (
        SURVEY.replace('    name = "grip_survey"\n',
                       '    name = "grip_survey"\n    requires_api = "1.99"\n'),
        "grip_survey", "requires handshake API 1.99, this handshake has API 1.0"),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_a_kind_whose_declaration_its_spec_cannot_meet_is_refused_in_one_line(
        case: str, tmp_path: Path) -> None:
    source, ep_name, expected = REFUSED[case]
    site = make_dist(tmp_path / "site", "survey-lab",
                     {"handshake.phases": {ep_name: "grip_survey:KIND"}},
                     {"grip_survey.py": source})
    proc = handshake(["validate", STEP], pythonpath=site)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "plug-in package 'survey-lab'" in lines[0] and expected in lines[0], lines[0]


def test_a_controller_type_that_needs_a_newer_api_is_refused(tmp_path: Path) -> None:
    source = ("import dataclasses\nfrom orchestrator.control.controllers import FAMILY\n"
              "TYPE = dataclasses.replace(FAMILY, name='future', requires_api='2.0')\n")
    site = make_dist(tmp_path / "site", "future-lab",
                     {"handshake.controllers": {"future": "future_type:TYPE"}},
                     {"future_type.py": source})
    proc = handshake(["plugins"], pythonpath=site)
    assert proc.returncode == 2, proc.stderr
    assert "plug-in package 'future-lab'" in proc.stderr
    assert "requires handshake API 2.0" in proc.stderr


def _study_protocol(tmp_path: Path, with_user_study: bool) -> Path:
    text = ("name: survey_study\nphases:\n  - {kind: calibrate_q0, mode: auto}\n"
            "  - {kind: grip_survey}\n")
    if with_user_study:
        text += "  - {kind: user_study, controllers: [C1, C2], repetitions: 1}\n"
    path = tmp_path / "survey_study.yaml"
    path.write_text(text)
    return path


@pytest.fixture
def survey_site(tmp_path: Path) -> Path:
    return make_dist(tmp_path / "site", "survey-lab",
                     {"handshake.phases": {"grip_survey": "grip_survey:KIND"}},
                     {"grip_survey.py": SURVEY})


def test_a_plug_in_questionnaire_beside_a_user_study_is_not_a_second_study(
        tmp_path: Path, survey_site: Path) -> None:
    protocol = _study_protocol(tmp_path, with_user_study=True)
    proc = handshake(["study", "init", str(tmp_path / "study"), "--protocol", str(protocol),
                      "--participants", "2"], pythonpath=survey_site)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "study" / "study.yaml").exists()


def test_a_protocol_with_only_a_plug_in_questionnaire_is_refused_by_study_init_in_one_line(
        tmp_path: Path, survey_site: Path) -> None:
    protocol = _study_protocol(tmp_path, with_user_study=False)
    proc = handshake(["study", "init", str(tmp_path / "study"), "--protocol", str(protocol),
                      "--participants", "2"], pythonpath=survey_site)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "no user_study phase (nor another kind that declares conditions)" in proc.stderr


LEGACY = '''
from dataclasses import dataclass
from orchestrator.phases.base import TrialHandler
from orchestrator.phases.kind import PhaseKind
from orchestrator.control.modes import OpenHand


@dataclass(frozen=True)
class Spec:
    name: str
    hold_s: float
    kind: str = "oldkind"


class Handler(TrialHandler):
    def start(self, t):
        return OpenHand()


class Kind(PhaseKind):
    name = "oldkind"
    spec = Spec
    defaults = {"hold_s": 1.0}
    handler = Handler
    participant = "still"

    def properties(self):
        return {"hold_s": {"type": "number", "exclusiveMinimum": 0, "default": 1.0}}


KIND = Kind()
'''


def test_a_kind_written_before_declared_parameters_still_validates(tmp_path: Path) -> None:
    site = make_dist(tmp_path / "site", "old-lab", {"handshake.phases": {"oldkind": "old:KIND"}},
                     {"old.py": LEGACY})
    protocol = tmp_path / "old.yaml"
    protocol.write_text("name: old\nphases:\n  - {kind: oldkind, hold_s: 2}\n")
    proc = handshake(["validate", str(protocol)], pythonpath=site)
    assert proc.returncode == 0, proc.stderr
    protocol.write_text("name: old\nphases:\n  - {kind: oldkind, hold_s: -2}\n")
    proc = handshake(["validate", str(protocol)], pythonpath=site)
    assert proc.returncode == 2 and f"{protocol}:3:29: phases[0].hold_s is -2" in proc.stderr
