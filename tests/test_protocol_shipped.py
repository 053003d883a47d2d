"""The shipped protocols validate, reproduce the thesis defaults, and agree with the schema."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
import yaml
from jsonschema import Draft202012Validator

from orchestrator.cli import main
from orchestrator.phases.calibrate_q0 import CalibrateQ0Spec
from orchestrator.phases.pseudorandom import PseudorandomSpec
from orchestrator.phases.step import StepSpec
from orchestrator.phases.user_study import UserStudySpec
from orchestrator.protocol import json_schema, load_protocol, parse_text

PROTOCOLS = Path(__file__).parent.parent / "protocols"
# Named, not globbed: a lab's own drafts beside them (protocols/local/, or a copy saved next to
# the shipped ones) are theirs to break, not the test suite's.
EXPECTED = ("calibrate_q0", "step", "pseudorandom", "delay_preference", "fsr_calibration",
            "user_study", "full_study")
SHIPPED = [PROTOCOLS / f"{name}.yaml" for name in EXPECTED]


def test_every_expected_protocol_is_shipped():
    assert all(p.is_file() for p in SHIPPED)


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_protocol_validates_with_its_hash_and_simulated_urls(path):
    p = load_protocol(path)
    assert p.name == path.stem
    assert p.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert p.text == path.read_text()
    assert p.hardware.hand.url == "qbsim://rig"
    assert p.hardware.sensors.url == "fsrsim://rig"


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_protocol_is_valid_under_the_published_schema_alone(path):
    """What an editor checks with `handshake schema` agrees with the loader."""
    data = yaml.safe_load(path.read_text())
    data = json.loads(json.dumps(data))  # int keys -> strings, as JSON editors see them
    assert list(Draft202012Validator(json_schema()).iter_errors(data)) == []


def test_schema_is_a_valid_draft_2020_12_schema():
    Draft202012Validator.check_schema(json_schema())


def test_validate_command_exits_0_with_one_line_per_file(capsys):
    assert main(["validate", *map(str, SHIPPED)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == len(SHIPPED) and all(": ok: " in line for line in out)


def test_schema_command_writes_the_schema(tmp_path, capsys):
    target = tmp_path / "protocol.schema.json"
    assert main(["schema", "--out", str(target)]) == 0
    assert json.loads(target.read_text()) == json_schema()
    assert main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out)["$schema"].endswith("2020-12/schema")


def test_user_study_reproduces_the_thesis():
    p = load_protocol(PROTOCOLS / "user_study.yaml")
    q0, study = p.phases
    assert isinstance(q0, CalibrateQ0Spec) and q0.mode == "manual"
    assert isinstance(study, UserStudySpec)
    assert study.controllers == ("C1", "C2", "C3", "C4", "C5")
    assert (study.repetitions, study.order, study.seed, study.scale) == (3, "blocks", None, 7)
    assert [q.id for q in study.questions] == ["Q1", "Q2", "Q3", "Q4", "Q5"]
    assert study.questions[3].high == "the robot was the leader"
    assert p.delay_s == 0.12 and p.rate_hz == 100
    assert p.calibration.force_map == (0.02, -2.86, 157.2)
    assert p.calibration.fsr.cubic == (2.86e-9, -1.85e-5, 0.049)
    assert p.calibration.q0_by_hand_size == {1: 8500, 2: 9000, 3: 10000, 4: 11000, 5: 12000}
    assert p.controllers["C4"].type == "preset" and p.controllers["C4"].params == {"preset": "C4"}


def test_full_study_chains_the_phases_as_the_thesis_did():
    p = load_protocol(PROTOCOLS / "full_study.yaml")
    assert [ph.kind for ph in p.phases] == ["calibrate_q0", "step", "pseudorandom",
                                            "delay_preference", "user_study"]


def test_a_minimal_protocol_gets_every_thesis_default():
    p = parse_text("name: tiny\nphases:\n  - kind: step\n  - {kind: pseudorandom, seed: 44}\n"
                   "  - kind: user_study\n")
    step, pr, study = p.phases
    assert isinstance(step, StepSpec) and isinstance(pr, PseudorandomSpec)
    assert (step.levels, step.hold_s, step.repeats) == ((8000, 15000), 3.0, 5)
    assert (pr.count, pr.hold_s, pr.repeats) == (44, 3.0, 5)
    assert study.controllers == ("C1", "C2", "C3", "C4", "C5") and len(study.questions) == 5
    assert set(p.controllers) == {"P", "C1", "C2", "C3", "C4", "C5"}
    assert p.safety.q_max == 19000 and p.safety.f_h_trip_n == 80.0
    assert (p.hardware.hand.url, p.hardware.hand.baudrate) == ("qbsim://rig", 2_000_000)
    assert [ph.name for ph in p.phases] == ["step", "pseudorandom", "user_study"]


def test_custom_controllers_and_a_load_cell_file_are_typed():
    p = parse_text(
        "name: custom\ncontrollers:\n  soft: {w: 0.25, F_int: 10}\n  prop: {k: 300}\n"
        "phases:\n  - {kind: user_study, controllers: [soft, prop], order: fixed}\n"
        "  - kind: fsr_calibration\n    load_cell: {file: palm.csv, column: F}\n"
    )
    soft, prop = p.controllers["soft"], p.controllers["prop"]
    assert (soft.type, soft.params) == ("family", {"w": 0.25, "F_int": 10})
    assert (prop.type, prop.params) == ("proportional", {"k": 300})
    cell = p.phases[1].load_cell
    assert (cell.channel, cell.file, cell.column, cell.newton_per_count) == (None, "palm.csv",
                                                                            "F", 1.0)
