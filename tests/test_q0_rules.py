"""q0 is never taken on trust: phases that need it refuse to start without it, and a manual
q0 confirmed with no contact ever seen needs a second, journaled confirmation."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from orchestrator.cli import main as handshake
from orchestrator.control.clock import VirtualClock
from orchestrator.run.launch import prepare_new
from orchestrator.simulation.rig import SimRunOptions, build_sim_rig, run_prepared

ROOT = Path(__file__).resolve().parent.parent


def test_pseudorandom_refuses_a_participant_without_q0(tmp_path: Path, capsys) -> None:
    code = handshake(["dry-run", str(ROOT / "protocols" / "pseudorandom.yaml"),
                      "--participant", "NQ01", "--sessions", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert "pseudorandom phase needs q0" in err and "NQ01 has no stored q0" in err
    assert not (tmp_path / "NQ01").exists() or not any((tmp_path / "NQ01").iterdir())


class ConfirmAtOnce:
    """An operator who presses c at once, twice if asked, with the hand never closed."""

    def __init__(self, presses: int) -> None:
        self.presses = presses
        self.sub: str | None = None
        self.next_t = 0.0

    def on_state(self, orch: Any, sub: str, plan: Any) -> None:
        self.sub = sub
        self.next_t = orch.clock.now() + 0.5

    def on_tick(self, orch: Any, rec: Any) -> None:
        t = rec.inputs.t
        if t < self.next_t:
            return
        self.next_t = t + 0.5
        if self.sub == "ready":
            orch.inputs.send("start", source="test")
        elif self.sub == "running" and self.presses > 0:
            self.presses -= 1
            orch.inputs.send("confirm", source="test")
        elif self.sub == "running":
            orch.inputs.send("quit", source="test")


def _run(tmp_path: Path, presses: int) -> tuple[dict, list[dict]]:
    clock = VirtualClock()
    prepared = prepare_new(ROOT / "protocols" / "calibrate_q0.yaml", "Q0Z", tmp_path, clock,
                           mode="dry-run")
    rig = build_sim_rig(prepared, clock)
    args = SimRunOptions(sessions=tmp_path, quiet=True)
    run_prepared(prepared, rig, clock, args, agent=ConfirmAtOnce(presses))
    session = prepared.session.path
    journal = [json.loads(x) for x in (session / "journal.jsonl").read_text().splitlines()]
    return json.loads((session / "manifest.json").read_text()), journal


def test_one_c_without_contact_does_not_set_q0(tmp_path: Path) -> None:
    manifest, journal = _run(tmp_path, presses=1)
    assert manifest["q0"] is None and manifest["status"] == "aborted"
    asked = [e for e in journal if e["event"] == "q0_confirm_without_contact"]
    assert len(asked) == 1 and asked[0]["q"] == 0
    assert not (tmp_path / "Q0Z" / "q0.json").exists()


def test_a_second_c_keeps_q0_and_the_journal_says_no_contact_was_seen(tmp_path: Path) -> None:
    manifest, journal = _run(tmp_path, presses=2)
    assert manifest["q0"] == 0 and manifest["status"] == "completed"
    events = [e["event"] for e in journal]
    assert events.index("q0_confirm_without_contact") < events.index(
        "q0_confirmed_without_contact") < events.index("q0_calibrated")
