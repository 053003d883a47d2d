"""A bug in a device plug-in's own code (its kind's open or channels, its model's evaluate)
is refused in one line naming the package, its version, the hook and the file:line; before
the run starts that is exit 2 with no session folder left behind, during the run it is the
plug-in fault path (hand opened, traceback.txt in the session)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.plugin_dists import ROOT, handshake, make_dist

STEP = str(ROOT / "protocols" / "step.yaml")

FAULTY = '''
import dataclasses
from orchestrator.devices import fsr_board, softhand


def _boom(*args):
    raise KeyError("boom")


class BadModel:
    def evaluate(self, raw):
        return 1 / 0


open_raises = dataclasses.replace(fsr_board.KIND, name="open_raises", open=_boom)
channels_raise = dataclasses.replace(fsr_board.KIND, name="channels_raise", channels=_boom)
evaluate_raises = dataclasses.replace(fsr_board.KIND, name="evaluate_raises",
                                      model=lambda calibration, threshold: BadModel())
hand_open_raises = dataclasses.replace(softhand.KIND, name="hand_open_raises", open=_boom)
guardian_raises = dataclasses.replace(softhand.KIND, name="guardian_raises", guardian_open=_boom)
'''
SENSORS = ("open_raises", "channels_raise", "evaluate_raises")


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("faulty-site")
    return make_dist(root, "handshake-faulty", {
        "handshake.sensors": {n: f"faultysensor:{n}" for n in SENSORS},
        "handshake.hands": {n: f"faultysensor:{n}" for n in ("hand_open_raises",
                                                             "guardian_raises")},
    }, {"faultysensor.py": FAULTY}, version="0.3.1")


def _rig(tmp_path: Path, sensor: str = "fsr_board", hand: str = "softhand") -> str:
    text = (ROOT / "rigs" / "sim.yaml").read_text()
    text = text.replace("driver: fsr_board", f"driver: {sensor}").replace(
        "driver: softhand", f"driver: {hand}")
    path = tmp_path / "rig.yaml"
    path.write_text(text)
    return str(path)


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize(("sensor", "hand", "hook"), [
    ("open_raises", "softhand", "force sensor 'open_raises': open() raised KeyError"),
    ("fsr_board", "hand_open_raises", "hand driver 'hand_open_raises': open() raised KeyError"),
    ("channels_raise", "softhand", "force sensor 'channels_raise': channels() raised KeyError"),
    ("fsr_board", "guardian_raises",
     "hand driver 'guardian_raises': guardian_open() raised KeyError"),
])
def test_a_raising_device_hook_is_one_line_with_exit_2_and_no_session_folder(
        site: Path, tmp_path: Path, sensor: str, hand: str, hook: str) -> None:
    sessions = tmp_path / "sessions"
    proc = handshake(["dry-run", STEP, "--rig", _rig(tmp_path, sensor, hand), "--participant",
                      "P91", "--sessions", str(sessions), "--quiet"], pythonpath=site)
    assert proc.returncode == 2, proc.stderr
    line = _one_line(proc.stderr)
    assert "plug-in package 'handshake-faulty' 0.3.1" in line and hook in line, line
    assert "faultysensor.py:" in line and "in _boom" in line, line
    assert not any(sessions.rglob("manifest.json")), "nothing was recorded: no folder kept"


def test_validate_with_a_raising_channels_is_one_line_exit_2(site: Path, tmp_path: Path) -> None:
    proc = handshake(["validate", STEP, "--rig", _rig(tmp_path, "channels_raise")],
                     pythonpath=site)
    assert proc.returncode == 2, proc.stderr
    line = _one_line(proc.stderr)
    assert "'handshake-faulty' 0.3.1" in line and "channels() raised KeyError" in line, line


def test_a_raising_model_evaluate_ends_the_run_naming_the_package_with_the_hand_opened(
        site: Path, tmp_path: Path) -> None:
    sessions = tmp_path / "sessions"
    proc = handshake(["dry-run", STEP, "--rig", _rig(tmp_path, "evaluate_raises"),
                      "--participant", "P92", "--sessions", str(sessions), "--quiet"],
                     pythonpath=site)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr, proc.stderr
    assert ("force sensor 'evaluate_raises' model (from handshake-faulty 0.3.1) raised "
            "ZeroDivisionError in evaluate") \
        in proc.stderr and "faultysensor.py:" in proc.stderr, proc.stderr
    (manifest_path,) = sessions.rglob("manifest.json")
    manifest = json.loads(manifest_path.read_text())
    assert manifest["hand_opened"] is True and manifest["status"] == "aborted"
    assert "ZeroDivisionError" in (manifest_path.parent / "traceback.txt").read_text()
