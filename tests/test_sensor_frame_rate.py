"""The sensor kind states its frame rate (``SensorKind.rate_hz``), so validate checks the
watchdog against it whatever the rate setting is called; and a dry run whose trial keeps
suspending on a stale heartbeat ends with that reason instead of spinning forever."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.plugin_dists import ROOT, handshake, make_dist

STEP = str(ROOT / "protocols" / "step.yaml")

SPS = '''
import dataclasses
from orchestrator.api import Emulator
from orchestrator.devices import fsr_board

K = fsr_board.KIND


def _fsr(s):
    s = dict(s)
    s["rate_hz"] = s.pop("sps", 100)
    return s


sps_board = dataclasses.replace(
    K, name="sps_board",
    settings=tuple(dataclasses.replace(p, name="sps") if p.name == "rate_hz" else p
                   for p in K.settings),
    open=lambda url, clock, s: K.open(url, clock, _fsr(s)),
    channels=lambda s: K.channels(_fsr(s)),
    emulator=Emulator(register=K.emulator.register,
                      sim_url=lambda world, s: K.emulator.sim_url(world, _fsr(s))))
sps_board_stated = dataclasses.replace(sps_board, name="sps_board_stated",
                                       rate_hz=lambda s: float(s["sps"]))
'''


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_dist(tmp_path_factory.mktemp("sps-site"), "handshake-sps", {
        "handshake.sensors": {n: f"spsboard:{n}" for n in ("sps_board", "sps_board_stated")},
    }, {"spsboard.py": SPS}, version="0.2.0")


def _rig(tmp_path: Path, driver: str, sps: int) -> str:
    text = (ROOT / "rigs" / "sim.yaml").read_text().replace(
        "driver: fsr_board", f"driver: {driver}").replace("rate_hz: 100", f"sps: {sps}")
    path = tmp_path / "rig.yaml"
    path.write_text(text)
    return str(path)


def test_validate_checks_the_watchdog_against_the_rate_the_kind_states(
        site: Path, tmp_path: Path) -> None:
    proc = handshake(["validate", STEP, "--rig", _rig(tmp_path, "sps_board_stated", 2)],
                     pythonpath=site)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "sensor_watchdog_s" in proc.stderr and "rate_hz 2" in proc.stderr, proc.stderr
    ok = handshake(["validate", STEP, "--rig", _rig(tmp_path, "sps_board_stated", 100)],
                   pythonpath=site)
    assert ok.returncode == 0, ok.stderr


def test_a_dry_run_whose_trial_keeps_suspending_ends_with_the_reason(
        site: Path, tmp_path: Path) -> None:
    sessions = tmp_path / "sessions"
    # no rate stated and no `rate_hz` setting: validate cannot know, the run must still end
    proc = handshake(["dry-run", STEP, "--rig", _rig(tmp_path, "sps_board", 2), "--participant",
                      "P06", "--sessions", str(sessions), "--quiet"], pythonpath=site,
                     timeout=90)
    assert proc.returncode != 0, proc.stderr
    assert "dry run stopped: trial 1 suspended" in proc.stderr, proc.stderr
    assert "sensor heartbeat" in proc.stderr, proc.stderr
    (manifest,) = sessions.rglob("manifest.json")
    data = json.loads(manifest.read_text())
    assert data["status"] == "aborted" and data["hand_opened"] is True
