"""The layers of a run's values, as the manifest records them: protocol < rig < participant <
command line, each value with its layer and the file:line (or option, or record) it came
from; a protocol that still carries hardware:/calibration: runs, overrides the rig, and says
so on stderr, in the journal and in the manifest."""

from __future__ import annotations

import json
from pathlib import Path

from orchestrator.cli import main
from orchestrator.protocol import load_protocol
from orchestrator.rigfile import parse_rig
from orchestrator.rigfile.layers import layered

ROOT = Path(__file__).resolve().parents[1]
LAB = """\
name: lab
devices:
  hand:    {driver: softhand, port: "qbsim://rig", settings: {id: 1}}
  sensors: {driver: fsr_board, port: "fsrsim://rig", settings: {rate_hz: 100}}
calibration:
  force_map:
    coefficients: [0.03, -2.5, 150.0]
    source: {session: sessions/P01/x, date: 2026-12-01, sha256: %s}
safety:
  f_max_n: 35
""" % ("ab" * 32)


def _line(path: Path, text: str) -> int:
    return next(i for i, ln in enumerate(path.read_text().splitlines(), 1) if text in ln)


def _manifest(sessions: Path) -> tuple[dict, Path]:
    (folder,) = [p for p in sessions.glob("*/*") if p.is_dir()]
    return json.loads((folder / "manifest.json").read_text()), folder


def test_the_manifest_names_the_layer_and_source_of_a_value_from_each_layer(tmp_path) -> None:
    rig = tmp_path / "lab.yaml"
    rig.write_text(LAB)
    sessions = tmp_path / "s"
    (sessions / "P01").mkdir(parents=True)
    (sessions / "P01" / "q0.json").write_text('{"q0": 9100}')  # the participant's own q0
    protocol = ROOT / "protocols" / "step.yaml"
    assert main(["dry-run", str(protocol), "--participant", "P01", "--seed", "3", "--rig",
                 str(rig), "--sessions", str(sessions), "--quiet"]) == 0
    m, folder = _manifest(sessions)
    eff = m["effective"]
    assert eff["safety.q_max"] == {"value": 19000, "layer": "protocol",
                                   "at": f"{protocol}:{_line(protocol, 'q_max:')}"}
    assert eff["calibration.force_map"] == {"value": [0.03, -2.5, 150.0], "layer": "rig",
                                            "at": f"{rig}:7"}  # coefficients:
    assert eff["safety.f_max_n"] == {"value": 35, "layer": "rig", "at": f"{rig}:10"}  # tighter
    assert eff["hardware.sensors.channels"]["layer"] == "default"  # neither gives it
    assert eff["q0"] == {"value": 9100, "layer": "participant",
                         "at": str(sessions / "P01" / "q0.json")}
    assert eff["seed"] == {"value": 3, "layer": "command line", "at": "--seed"}
    assert m["rig"]["name"] == "lab" and (folder / "rig.yaml").read_text() == LAB


def test_the_command_line_port_wins_over_the_rigs() -> None:
    rig = parse_rig(LAB, "lab.yaml")
    lay = layered(load_protocol("step"), rig, cli={"--hand": "/dev/ttyUSB3"})
    assert lay.values["hardware.hand.port"].as_json() == {
        "value": "/dev/ttyUSB3", "layer": "command line", "at": "--hand"}
    assert lay.protocol.hardware.hand.url == "/dev/ttyUSB3"
    assert lay.protocol.devices.hand_url == "/dev/ttyUSB3"
    assert lay.protocol.calibration.force_map == (0.03, -2.5, 150.0)
    assert lay.protocol.safety.f_max_n == 35.0


def test_a_protocol_with_its_own_hardware_and_calibration_runs_as_a_reported_override(
        tmp_path, capsys) -> None:
    old = tmp_path / "old.yaml"  # written before rig profiles: it carries the rig
    old.write_text((ROOT / "protocols" / "step.yaml").read_text().replace(
        "\nsafety:", "\nhardware:\n  sensors: {url: \"fsrsim://rig\", rate_hz: 100}\n"
        "calibration:\n  force_map: [0.02, -2.86, 157.2]\n\nsafety:", 1))
    rig = tmp_path / "lab.yaml"
    rig.write_text(LAB)
    sessions = tmp_path / "s"
    assert main(["dry-run", str(old), "--participant", "P02", "--rig", str(rig),
                 "--sessions", str(sessions), "--quiet"]) == 0
    err = capsys.readouterr().err
    (note,) = [ln for ln in err.splitlines() if ln.startswith("note:")]
    assert "carries calibration: and hardware:" in note and f"override {rig}'s" in note
    m, folder = _manifest(sessions)
    assert m["effective"]["calibration.force_map"] == {
        "value": [0.02, -2.86, 157.2], "layer": "protocol", "at": f"{old}:{_line(old, 'force_map')}"}
    events = [json.loads(ln) for ln in (folder / "journal.jsonl").read_text().splitlines()]
    (ev,) = [e for e in events if e.get("event") == "protocol_overrides_rig"]
    assert "calibration.force_map" in ev["keys"] and "hardware.sensors.port" in ev["keys"]
