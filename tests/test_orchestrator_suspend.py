"""The operator suspends a running trial (the participant pulled out): the hand opens at once,
the trial waits in ``suspended`` until the operator confirms, and is then redone from its start
with the partial recording kept aside — never automatically."""

from __future__ import annotations

import csv
import json

from orchestrator.run.launch import prepare_new
from orchestrator.simulation.operator import SimulatedOperator
from orchestrator.simulation.rig import SimRunOptions, build_sim_rig, clock_for, run_prepared

PROTOCOL = """\
name: short_step
hardware:
  hand: {url: "qbsim://rig"}
  sensors: {url: "fsrsim://rig"}
phases:
  - {kind: step, levels: [8000, 12000], hold_s: 1.0, repeats: 1, rest_s: 0.3}
"""


class SuspendingOperator(SimulatedOperator):
    """Presses ``s`` once, 1.0 s into the first run of the trial, and confirms 2 s later."""

    def __init__(self, participant) -> None:
        super().__init__(participant)
        self.suspended_at: float | None = None
        self.confirmed_at: float | None = None

    def on_tick(self, orch, rec) -> None:
        t = rec.inputs.t
        sub = orch.sub_state
        if sub == "running" and self.suspended_at is None and t - orch.handler.t_start >= 1.0:
            self.suspended_at = t
            orch.inputs.send("suspend", source="simulated-operator")
            return
        if sub == "suspended":
            if t - self.suspended_at >= 2.0 and self.confirmed_at is None:
                self.confirmed_at = t
                orch.inputs.send("confirm", source="simulated-operator")
            return  # the base class would confirm after 0.5 s
        super().on_tick(orch, rec)


def test_operator_suspend_opens_the_hand_waits_for_confirm_and_redoes_the_trial(tmp_path):
    protocol = tmp_path / "short_step.yaml"
    protocol.write_text(PROTOCOL)
    clock = clock_for(False)
    prepared = prepare_new(protocol, "U01", tmp_path, clock, mode="dry-run")
    rig = build_sim_rig(prepared, clock)
    operator = SuspendingOperator(rig.participant)
    args = SimRunOptions(sessions=tmp_path, quiet=True)
    outcome = run_prepared(prepared, rig, clock, args, agent=operator)

    assert outcome.status == "completed"
    session = outcome.session_path
    events = [json.loads(x) for x in (session / "journal.jsonl").read_text().splitlines()]
    names = [e["event"] for e in events]
    assert "trial_suspended" in names and "suspension_confirmed" in names
    suspended = next(e for e in events if e["event"] == "trial_suspended")
    assert suspended["source"] == "operator" and suspended["trial"] == 1
    # nothing moved on before the confirm: the redo started after it
    confirm_t = next(e["t"] for e in events if e["event"] == "suspension_confirmed")
    starts = [e["t"] for e in events if e["event"] == "trial_started"]
    assert len(starts) == 2 and starts[1] >= confirm_t >= operator.suspended_at + 2.0
    # the partial recording is kept aside and ends with the hand opening
    partial = session / "01-step-interrupted-1.csv"
    with partial.open() as f:
        rows = list(csv.DictReader(f))
    assert rows and float(rows[-1]["t"]) <= operator.suspended_at + 0.011
    with (session / "01-step.csv").open() as f:
        redo = list(csv.DictReader(f))
    assert {int(r["level"]) for r in redo} >= {8000, 12000}
    assert json.loads((session / "manifest.json").read_text())["completed_trials"] == [1]


def test_suspend_is_a_key_the_panel_offers_while_a_trial_runs():
    from orchestrator.operator.keys import DEFAULT_KEYMAP
    from orchestrator.operator.panel_state import keys_for as _keys_for

    assert DEFAULT_KEYMAP["s"] == ("suspend", None)
    keys = dict(_keys_for("running", type("H", (), {"keys": ()})(), None))
    assert "s" in keys and "suspend" in keys["s"]
    assert "s" not in dict(_keys_for("ready", None, None))
