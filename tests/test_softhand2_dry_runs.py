"""Every shipped protocol dry-runs on the simulated SoftHand 2 rig (rigs/sim-softhand2.yaml),
shortened (one repeat of each trial, a few pseudorandom levels) so the test stays quick; the
trial files keep their first columns and add each motor's after all the others."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from orchestrator.recording.session import CLOCK_COLUMNS, TRIAL_COLUMNS, motor_columns
from tests.reference_trials import PROTOCOLS

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "rigs" / "sim-softhand2.yaml"
MOTORS = ["motor1_q", "motor2_q", "motor1_ref", "motor2_ref", "motor1_mA", "motor2_mA"]


def shortened(name: str, folder: Path) -> Path:
    """The shipped protocol with one repeat per trial and at most four pseudorandom levels."""
    data = yaml.safe_load((ROOT / "protocols" / f"{name}.yaml").read_text())
    for phase in data["phases"]:
        for key in ("repeats", "repetitions"):
            if key in phase:
                phase[key] = 1
        if "count" in phase:
            phase["count"] = min(int(phase["count"]), 4)
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_the_motor_columns_are_named_per_motor_and_none_for_one_motor():
    assert motor_columns(2) == MOTORS
    assert motor_columns(1) == []


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    root = tmp_path_factory.mktemp("sh2")
    out = {}
    for name in PROTOCOLS:  # calibrate_q0 first: later protocols read the stored q0
        proc = subprocess.run(
            [sys.executable, "-m", "orchestrator", "dry-run", str(shortened(name, root)),
             "--participant", "ref01", "--seed", "7", "--rig", str(RIG), "--sessions",
             str(root / "sessions"), "--quiet"],
            capture_output=True, text=True, cwd=ROOT, timeout=300, stdin=subprocess.DEVNULL)
        out[name] = (proc, Path(proc.stdout.strip().splitlines()[-1]) if proc.stdout else None)
    return out


@pytest.mark.parametrize("name", PROTOCOLS)
def test_each_shipped_protocol_dry_runs_on_the_softhand_2_rig(sessions, name):
    proc, session = sessions[name]
    assert proc.returncode == 0, proc.stderr
    manifest = json.loads((session / "manifest.json").read_text())
    device = manifest["hardware"]["hand_device"]
    assert (device["device_type"], device["motors"], device["homed"]) == ("006/020", 2, True)
    assert manifest["effective"]["hardware.hand.driver"]["value"] == "softhand2"
    ended = [json.loads(line) for line in (session / "journal.jsonl").read_text().splitlines()
             if '"run_ended"' in line]
    assert ended and ended[-1]["status"] == "completed" and ended[-1]["hand_opened"]
    trials = [f for f in sorted(session.glob("*.csv")) if not f.name.startswith("responses")]
    assert trials
    for trial in trials:
        rows = list(csv.reader(trial.open()))
        header = rows[0]
        assert header[:len(TRIAL_COLUMNS)] == TRIAL_COLUMNS
        assert header[-len(MOTORS) - len(CLOCK_COLUMNS):] == CLOCK_COLUMNS + MOTORS
        at = {c: header.index(c) for c in ("q_output", "q_ref", *MOTORS)}
        for row in rows[1:]:
            p1, p2 = int(row[at["motor1_q"]]), int(row[at["motor2_q"]])
            assert int(row[at["q_output"]]) == p1 + p2  # the measured closure: both motors
            assert int(row[at["q_ref"]]) == pytest.approx(
                int(row[at["motor1_ref"]]) + int(row[at["motor2_ref"]]), abs=1)
