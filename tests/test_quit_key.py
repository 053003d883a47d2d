"""`q` ends the run early by choice, as the guide says: the hand opens, the session is kept
as aborted (resumable), and the exit code is 0 — not 3, which is the emergency stop's."""

from __future__ import annotations

import json
from pathlib import Path

from orchestrator.control.clock import VirtualClock
from orchestrator.run.launch import prepare_new
from orchestrator.simulation.rig import SimRunOptions, build_sim_rig, run_prepared
from tests.test_q0_rules import ROOT, ConfirmAtOnce


def test_q_ends_the_run_with_exit_0_and_a_resumable_session(tmp_path: Path) -> None:
    clock = VirtualClock()
    prepared = prepare_new(ROOT / "protocols" / "calibrate_q0.yaml", "QK1", tmp_path, clock,
                           mode="dry-run")
    rig = build_sim_rig(prepared, clock)
    args = SimRunOptions(sessions=tmp_path, quiet=True)
    outcome = run_prepared(prepared, rig, clock, args, agent=ConfirmAtOnce(presses=0))
    assert outcome.exit_code == 0 and outcome.status == "aborted"
    manifest = json.loads((prepared.session.path / "manifest.json").read_text())
    assert manifest["reason"] == "operator ended the run (q)"
    assert manifest["hand_opened"] is True and manifest["exit_code"] == 0
