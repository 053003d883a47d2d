"""The live panel reads the run through a public, frozen view (``Orchestrator.view``), never
the orchestrator's private attributes."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path
from typing import Any

import pytest

from orchestrator.control.clock import VirtualClock
from orchestrator.operator.panel_state import PanelFeed, RunView
from orchestrator.run.launch import prepare_new
from orchestrator.simulation.operator import SimulatedOperator
from orchestrator.simulation.rig import SimRunOptions, build_sim_rig, run_prepared

ROOT = Path(__file__).resolve().parent.parent


def test_no_operator_module_reads_a_private_attribute_of_another_object():
    found = []
    for path in sorted((ROOT / "orchestrator" / "operator").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                    and not node.attr.startswith("__")
                    and not (isinstance(node.value, ast.Name)
                             and node.value.id in ("self", "cls"))):
                found.append(f"{path.name}:{node.lineno}: .{node.attr}")
    assert found == []


class Viewer(SimulatedOperator):
    """The simulated operator, keeping the views and panels of the running trials."""

    def __init__(self, participant: Any) -> None:
        super().__init__(participant)
        self.feed = PanelFeed()
        self.views: list[RunView] = []
        self.paths: list[tuple[str, ...]] = []

    def on_tick(self, orch: Any, rec: Any) -> None:
        view = orch.view()
        if view.sub_state == "running":
            self.views.append(view)
            self.paths.append(self.feed.snapshot(view, rec).state_path)
        super().on_tick(orch, rec)


def test_the_view_is_frozen_and_says_what_the_panel_shows(tmp_path: Path) -> None:
    clock = VirtualClock()
    prepared = prepare_new(ROOT / "protocols" / "step.yaml", "PV01", tmp_path, clock,
                           mode="dry-run")
    rig = build_sim_rig(prepared, clock)
    viewer = Viewer(rig.participant)
    outcome = run_prepared(prepared, rig, clock, SimRunOptions(sessions=tmp_path, quiet=True),
                           agent=viewer)
    assert outcome.status == "completed"
    view = viewer.views[0]
    with pytest.raises(dataclasses.FrozenInstanceError):
        view.paused = True  # type: ignore[misc]
    assert view.plan.index == 1 and view.trial_in_phase[0] == 1
    assert viewer.paths[0][:2] == (view.plan.phase_name, f"trial 1/{view.trial_in_phase[1]}")
    assert len(viewer.feed.trace) > 0
