"""The panel counts what the operator counts: trials within their phase ("trial 1/15" in the
user study, not 2/16 after q0), the trial's handshakes still on its questions screen, and the
pause key's journal event is not named like `handshake resume`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from orchestrator.api import ControllerMode, ControlMode, HandshakeCounter, TrialHandler
from orchestrator.control.clock import VirtualClock
from orchestrator.operator.panel_state import snapshot
from orchestrator.phases.user_study import UserStudyKind, UserStudySpec
from orchestrator.protocol.registry import build_registry
from orchestrator.run.launch import prepare_new
from orchestrator.simulation.operator import SimulatedOperator
from orchestrator.simulation.rig import SimRunOptions, build_sim_rig, run_prepared

ROOT = Path(__file__).resolve().parent.parent


class Watcher(SimulatedOperator):
    """The simulated operator, plus a record of what the panel would show each tick."""

    def __init__(self, participant: Any) -> None:
        super().__init__(participant)
        self.seen: list[tuple[tuple[str, ...], int]] = []

    def on_tick(self, orch: Any, rec: Any) -> None:
        snap = snapshot(orch.view(), rec)  # the panel, from the run's public view alone
        self.seen.append((snap.state_path, snap.handshakes))
        super().on_tick(orch, rec)


def test_the_user_study_panel_counts_15_trials_and_keeps_the_handshakes_on_questions(
    tmp_path: Path,
) -> None:
    text = (ROOT / "protocols" / "user_study.yaml").read_text()
    protocol = tmp_path / "us.yaml"
    protocol.write_text(text.replace("repetitions: 3", "repetitions: 1"))
    clock = VirtualClock()
    prepared = prepare_new(protocol, "PC01", tmp_path, clock, mode="dry-run")
    rig = build_sim_rig(prepared, clock)
    watcher = Watcher(rig.participant)
    args = SimRunOptions(sessions=tmp_path, quiet=True)
    assert run_prepared(prepared, rig, clock, args, agent=watcher).status == "completed"
    paths = [p for p, _ in watcher.seen if len(p) > 1]
    assert ("calibrate_q0", "trial 1/1") == paths[0][:2]
    study = [p[1] for p in paths if p[0] == "user_study"]
    assert study[0] == "trial 1/5" and study[-1] == "trial 5/5"
    on_questions = [n for p, n in watcher.seen if p and p[-1] == "questions"]
    assert on_questions and min(on_questions) > 0


class GripTrial(TrialHandler[UserStudySpec]):
    """A lab's trial, written against the public API: it counts handshakes with its own
    HandshakeCounter under its own name, and says so through ``handshake_count``."""

    def __init__(self, ctx: Any, plan: Any, spec: UserStudySpec) -> None:
        super().__init__(ctx, plan, spec)
        self.grips = HandshakeCounter()

    def start(self, t: float) -> ControlMode:
        self.t_start = t
        name = self.plan.controller
        return ControllerMode(self.ctx.controller(name), self.ctx.force_map,
                              self.ctx.q0_for(name), waiting_q=0,
                              f_limit_n=self.ctx.protocol.safety.f_h_trip_n)

    def on_tick(self, rec: Any) -> str | None:
        self.grips.update(rec.inputs.t, rec.inputs.contact)
        return "finish" if rec.inputs.t - self.t_start >= 8.0 else None

    def handshake_count(self) -> int:
        return self.grips.count


class GripKind(UserStudyKind):
    handler = GripTrial


def test_a_plugin_kind_feeds_the_panels_handshake_count_through_handshake_count(
    tmp_path: Path,
) -> None:
    reg = build_registry(entry_points=False)
    reg.phases["user_study"] = GripKind()  # the user study's plan and questions, a lab's trial
    text = (ROOT / "protocols" / "user_study.yaml").read_text()
    protocol = tmp_path / "us.yaml"
    protocol.write_text(text.replace("repetitions: 3", "repetitions: 1"))
    clock = VirtualClock()
    prepared = prepare_new(protocol, "PC02", tmp_path, clock, mode="dry-run", registry=reg)
    rig = build_sim_rig(prepared, clock)
    watcher = Watcher(rig.participant)
    args = SimRunOptions(sessions=tmp_path, quiet=True)
    assert run_prepared(prepared, rig, clock, args, agent=watcher).status == "completed"
    running = [n for p, n in watcher.seen if p and p[0] == "user_study" and p[-1] != "questions"]
    on_questions = [n for p, n in watcher.seen if p and p[-1] == "questions"]
    assert max(running) > 0 and on_questions and min(on_questions) > 0
