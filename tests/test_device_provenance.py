"""The session manifest names the real hand and sensor kinds and their packages:
``provenance.plugins`` lists the device kinds with their distribution like phase kinds, and
the hardware identity names the sensor's device, on the simulated and the real rig."""

from __future__ import annotations

import json
from pathlib import Path

from tests.plugin_dists import ROOT, handshake, make_dist

STEP = str(ROOT / "protocols" / "step.yaml")

OTHER = '''
import dataclasses
from orchestrator.devices import fsr_board


def _open(url, clock, settings):
    board = fsr_board.KIND.open(url, clock, settings)
    board.device = "other board"
    return board


other_board = dataclasses.replace(fsr_board.KIND, name="other_board", open=_open)
'''


def test_a_dry_run_manifest_names_the_sensor_kind_its_package_and_its_device(
        tmp_path: Path) -> None:
    site = make_dist(tmp_path / "site", "handshake-other", {
        "handshake.sensors": {"other_board": "otherboard:other_board"}},
        {"otherboard.py": OTHER}, version="2.5.0")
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


def test_a_real_run_names_a_device_without_an_identity_by_its_device_and_port() -> None:
    from orchestrator.control.clock import VirtualClock
    from orchestrator.devices import fsr_board
    from orchestrator.launch import _identity

    board = fsr_board.KIND.open("/dev/ttyACM9", VirtualClock(), {})
    assert _identity(board) == f"{board.device} on /dev/ttyACM9"
