"""The rig profile as data: the shipped simulated rig is valid, a bad profile is refused with
every problem at file:line:col (one line each, no traceback), a rig safety bound looser than
the protocol's is refused at the rig's line, and a phase whose kind needs more of the force
sensor than the rig's gives is refused at the phase's kind: with the rig's device line."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator import shipped
from orchestrator.api import (
    Emulator,
    ForceReading,
    Needs,
    Param,
    SensorKind,
)
from orchestrator.cli import main
from orchestrator.protocol import load_protocol
from orchestrator.rigfile import RigError, load_rig, parse_rig
from orchestrator.rigfile.capability import rig_problems_for

SIM = Path(__file__).resolve().parents[1] / "rigs" / "sim.yaml"

RIG = """\
name: lab
devices:
  hand:    {{driver: softhand, port: "/dev/serial/by-id/usb-qb", settings: {{id: 1}}}}
  sensors: {{driver: {sensor}, port: "/dev/serial/by-id/usb-cell", settings: {{}}}}
calibration:
  force_map: {{coefficients: [0.02, -2.86, 157.2], source: {{reference: thesis}}}}
safety: {safety}
"""


def test_the_shipped_sim_rig_is_valid_and_is_package_data_like_the_protocols() -> None:
    rig = load_rig(SIM)
    assert (rig.name, rig.hand.driver, rig.sensors.driver) == ("sim", "softhand", "fsr_board")
    assert rig.sensors.settings["channels"] == 4  # FSR1..3 and the palm's load cell
    assert shipped.rig_path("sim") is not None and shipped.rig_path("sim").read_bytes() == (
        SIM.read_bytes())
    assert rig.at(("calibration", "force_map")).startswith(f"{SIM}:")


def test_every_problem_of_a_bad_profile_is_at_its_file_line_and_column(tmp_path) -> None:
    bad = tmp_path / "rig.yaml"
    bad.write_text("name: lab\ndevices:\n  hand: {driver: softhnd, port: /dev/x}\n"
                   "  sensors: {driver: fsr_board, port: /dev/y, settings: {channels: 7}}\n"
                   "calibration:\n  force_map: {coefficients: [1, 2]}\n")
    with pytest.raises(RigError) as err:
        load_rig(bad)
    lines = [str(p) for p in err.value.problems]
    assert f"{bad}:3:18: devices.hand.driver: unknown driver 'softhnd' (did you mean " \
           "'softhand'?); installed: softhand" in lines[0]
    assert any(ln.startswith(f"{bad}:4:") and "channels is 7" in ln for ln in lines)
    assert any(ln.startswith(f"{bad}:6:") and "lacks the key 'source'" in ln for ln in lines)


def test_a_fit_from_a_file_must_name_its_date_and_hash() -> None:
    with pytest.raises(RigError) as err:
        parse_rig(RIG.format(sensor="fsr_board", safety="{}").replace(
            "source: {reference: thesis}", "source: {file: fit.csv}"), "lab.yaml")
    (problem,) = err.value.problems
    assert (problem.line, problem.col) == (6, 59)  # the source's mapping
    assert "names a file but not its date and sha256" in problem.message


def test_a_malformed_rig_file_is_one_line_without_a_traceback(tmp_path, capsys) -> None:
    bad = tmp_path / "rig.yaml"
    bad.write_text("name: lab\ndevices: [\n")
    code = main(["dry-run", "step", "--rig", str(bad), "--sessions", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert err.strip().splitlines() == [f"{bad}:3:1: YAML syntax: expected the node content, "
                                        "but found '<stream end>' (while parsing a flow node); "
                                        "allowed: well-formed YAML (mind indentation, colons, "
                                        "quotes and brackets)"]
    assert not (tmp_path / "s").exists()


def test_a_rig_bound_looser_than_the_protocols_is_refused_at_the_rigs_line(tmp_path) -> None:
    rig = parse_rig(RIG.format(sensor="fsr_board", safety="{f_max_n: 45, q_max: 18000}"),
                    "lab.yaml")
    problems = rig_problems_for(load_protocol("user_study"), rig)  # f_max_n: 40 there
    assert [(p.file, p.line, p.col) for p in problems] == [("lab.yaml", 7, 19)]
    assert "safety.f_max_n 45 is looser than the protocol's 40" in problems[0].message
    assert "a rig profile may only tighten" in problems[0].message


def _one_cell() -> SensorKind:
    """A force sensor that reports newtons on one channel (a load cell), as a device plug-in
    declares it through the public API."""

    class Model:
        def evaluate(self, raw):  # raw values are millinewtons
            f = raw[0] / 1000.0
            return ForceReading(f, f, f >= 0.1)

    return SensorKind(name="one_cell", description="one load cell, newtons",
                      open=lambda url, clock, s: None,  # type: ignore[arg-type,return-value]
                      model=lambda c, t: Model(),  # type: ignore[arg-type,return-value]
                      emulator=Emulator(register=lambda: None, sim_url=lambda w, s: "x://"),
                      channels=lambda s: 1, reports="newtons",
                      settings=(Param("bits/s", name="baudrate", default=115200),))


@pytest.fixture
def one_cell_rig(monkeypatch):
    """The device registry with the one-channel load cell added."""
    from orchestrator import devices
    from orchestrator.rigfile import schema

    reg = devices.build_device_registry(entry_points=False)
    reg.add_sensor(_one_cell(), "tests", "0")
    monkeypatch.setattr(devices, "device_registry", lambda: reg)
    for cached in (schema.rig_schema, schema.rig_validator):
        cached.cache_clear()
    yield
    for cached in (schema.rig_schema, schema.rig_validator):
        cached.cache_clear()


def test_validate_refuses_a_three_channel_phase_on_a_one_channel_newton_sensor(
        one_cell_rig, tmp_path, capsys) -> None:
    from orchestrator.protocol.registry import registry

    assert registry().phase("fsr_calibration").roles.needs == Needs(3, True)
    rig = tmp_path / "cell.yaml"
    rig.write_text(RIG.format(sensor="one_cell", safety="{}"))
    assert main(["validate", "protocols/step.yaml", "--rig", str(rig)]) == 0
    capsys.readouterr()
    assert main(["validate", "protocols/fsr_calibration.yaml", "--rig", str(rig)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("protocols/fsr_calibration.yaml:12:5: phase 'fsr_calibration' "
                           "(kind fsr_calibration) needs raw counts on 3 force channels; the "
                           f"rig's sensors (one_cell, {rig}:4) give 1 channel in newtons")
    assert main(["dry-run", "fsr_calibration", "--rig", str(rig), "--sessions",
                 str(tmp_path / "s")]) == 2  # refused before any folder or port
    assert not (tmp_path / "s").exists()


def test_the_profile_is_the_option_then_the_variable_then_the_default_files(
        tmp_path, monkeypatch) -> None:
    from orchestrator.rigfile.locate import ENV, choose

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv(ENV, raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    assert choose(None, real=True).shown == "rigs/sim.yaml"  # nothing found: the sim rig
    user = tmp_path / "config" / "handshake" / "rig.yaml"
    user.parent.mkdir(parents=True)
    user.write_text("x")
    assert choose(None, real=True).path == user
    Path("rig.yaml").write_text("x")
    assert choose(None, real=True).path == Path("rig.yaml")  # the folder's before the user's
    assert choose(None, real=False).shown == "rigs/sim.yaml"  # a dry run skips both
    monkeypatch.setenv(ENV, str(tmp_path / "env.yaml"))
    assert (choose(None, real=False).path, choose(None, real=True).how) == (
        tmp_path / "env.yaml", ENV)
    assert choose("other.yaml", real=True).how == "--rig"
    assert choose("sim", real=True).shown == "rigs/sim.yaml"  # a shipped profile's name
