"""The session manifest names the real hand and sensor kinds and their packages:
``provenance.plugins`` lists the device kinds with their distribution like phase kinds, the
hardware identity names the sensor's device, on the simulated and the real rig, and a
setting the rig leaves out is an effective value at its declared default; `handshake
plugins` shows each device's settings with their defaults."""

from __future__ import annotations

import json
from pathlib import Path

from tests.plugin_dists import ROOT, handshake, make_dist

STEP = str(ROOT / "protocols" / "step.yaml")

OTHER = '''
import dataclasses
from orchestrator.api import Param
from orchestrator.devices import fsr_board


def _open(url, clock, settings):
    board = fsr_board.KIND.open(url, clock, {k: v for k, v in settings.items() if k != "gain"})
    board.device = "other board"
    return board


other_board = dataclasses.replace(
    fsr_board.KIND, name="other_board", open=_open,
    settings=fsr_board.KIND.settings + (Param("amplifier gain", name="gain", default=4),))
'''


def _site(tmp_path: Path) -> Path:
    return make_dist(tmp_path / "site", "handshake-other", {
        "handshake.sensors": {"other_board": "otherboard:other_board"}},
        {"otherboard.py": OTHER}, version="2.5.0")


def test_a_dry_run_manifest_names_the_sensor_kind_its_package_and_its_device(
        tmp_path: Path) -> None:
    site = _site(tmp_path)
    rig = tmp_path / "rig.yaml"
    rig.write_text((ROOT / "rigs" / "sim.yaml").read_text().replace(
        "driver: fsr_board", "driver: other_board"))
    sessions = tmp_path / "sessions"
    proc = handshake(["dry-run", STEP, "--rig", str(rig), "--participant", "P01",
                      "--sessions", str(sessions), "--quiet"], pythonpath=site)
    assert proc.returncode == 0, proc.stderr
    (path,) = sessions.rglob("manifest.json")
    manifest = json.loads(path.read_text())
    plugins = {(p["role"], p["name"]): p for p in manifest["provenance"]["plugins"]}
    sensor = plugins[("force sensor", "other_board")]
    assert (sensor["distribution"], sensor["version"]) == ("handshake-other", "2.5.0")
    assert sensor["loaded_from"].endswith("otherboard.py")
    assert plugins[("hand driver", "softhand")]["distribution"] == "handshake-orchestrator"
    assert manifest["provenance"]["packages"]["handshake-other"] == "2.5.0"
    assert manifest["hardware"]["sensors"].startswith("emulated other board")
    gain = manifest["effective"]["hardware.sensors.gain"]
    assert (gain["value"], gain["layer"]) == (4, "default"), gain
    model = manifest["effective"]["calibration.sensor_model.rm_ohm"]
    assert model["layer"] == "rig"  # the rig gives it; a model param left out is a default


def test_handshake_plugins_shows_each_devices_settings_with_their_defaults(
        tmp_path: Path) -> None:
    site = _site(tmp_path)
    listed = handshake(["plugins", "--json"], pythonpath=site)
    assert listed.returncode == 0, listed.stderr
    row = next(r for r in json.loads(listed.stdout) if r["name"] == "other_board")
    settings = {p["name"]: p["default"] for p in row["settings"]}
    assert settings["gain"] == 4 and settings["rate_hz"] == 100.0
    assert {p["name"] for p in row["model_params"]} == {"rm_ohm", "noise_counts", "cubic"}
    table = handshake(["plugins"], pythonpath=site)
    assert "gain=4" in table.stdout.replace("\n", " "), table.stdout


def test_a_real_run_names_a_device_without_an_identity_by_its_device_and_port() -> None:
    from orchestrator.control.clock import VirtualClock
    from orchestrator.devices import fsr_board
    from orchestrator.run.launch import _identity

    board = fsr_board.KIND.open("/dev/ttyACM9", VirtualClock(), {})
    assert _identity(board) == f"{board.device} on /dev/ttyACM9"
