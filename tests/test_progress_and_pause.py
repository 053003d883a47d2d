"""The fast dry run's progress bar ends at N/N (it stopped at N-1/N), and the pause key's
journal events are paused/unpaused, never 'resumed', which is `handshake resume`'s."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

from rich.console import Console

from orchestrator.control.clock import VirtualClock
from orchestrator.operator import progress
from orchestrator.run.launch import prepare_new
from orchestrator.simulation.operator import SimulatedOperator
from orchestrator.simulation.rig import SimRunOptions, build_sim_rig, run_prepared

ROOT = Path(__file__).resolve().parent.parent


def _run(tmp_path: Path, agent_for: Any = None, quiet: bool = True) -> Path:
    clock = VirtualClock()
    prepared = prepare_new(ROOT / "protocols" / "step.yaml", "PB01", tmp_path, clock,
                           mode="dry-run")
    rig = build_sim_rig(prepared, clock)
    args = SimRunOptions(sessions=tmp_path, quiet=quiet)
    agent = agent_for(rig.participant) if agent_for else None
    assert run_prepared(prepared, rig, clock, args, agent=agent).status == "completed"
    return prepared.session.path


def test_the_progress_bar_ends_at_every_trial_done(tmp_path: Path, monkeypatch) -> None:
    screen = io.StringIO()
    monkeypatch.setattr(progress, "Console", lambda **_: Console(
        file=screen, force_terminal=True, width=120, color_system=None))
    _run(tmp_path, quiet=False)
    assert "5/5" in screen.getvalue().splitlines()[-1] or "5/5" in screen.getvalue()[-400:]


class PausesOnce(SimulatedOperator):
    """The simulated operator, who also pauses and un-pauses before the first trial."""

    def __init__(self, participant: Any) -> None:
        super().__init__(participant)
        self.done = False

    def on_tick(self, orch: Any, rec: Any) -> None:
        if not self.done and orch.sub_state == "ready":
            orch.inputs.send("pause", source="test")
            orch.inputs.send("resume", source="test")
            self.done = True
        super().on_tick(orch, rec)


def test_the_pause_key_journals_paused_and_unpaused(tmp_path: Path) -> None:
    session = _run(tmp_path, PausesOnce)
    events = [json.loads(x)["event"] for x in (session / "journal.jsonl").read_text().splitlines()]
    assert events.count("paused") == 1 and events.count("unpaused") == 1
    assert "resumed" not in events
