"""The hierarchical machine built from a frozen schedule: its shape, its guarantees, its diagram."""

from __future__ import annotations

import io
from contextlib import redirect_stdout
from pathlib import Path

import pytest
from transitions import MachineError

from orchestrator.cli import main as handshake
from orchestrator.protocol import load_protocol
from orchestrator.protocol.schedule import build_schedule
from orchestrator.run.machine import (
    ABORTED,
    COMPLETED,
    EMERGENCY,
    RunModel,
    build_machine,
    machine_definition,
    trial_nodes,
)
from tests.test_protocol_shipped import SHIPPED as PROTOCOLS  # noqa: E402


def _schedule(name: str = "full_study.yaml"):
    protocol = load_protocol(Path(__file__).resolve().parents[1] / "protocols" / name)
    return build_schedule(protocol, "P01").trials, protocol.kind_of


def _leaf_states(states: list[dict], prefix: str = "") -> list[str]:
    out = []
    for st in states:
        name = f"{prefix}{st['name']}"
        children = st.get("children")
        if children:
            out += _leaf_states([c if isinstance(c, dict) else {"name": c} for c in children],
                                f"{name}.")
        else:
            out.append(name)
    return out


def test_every_live_state_reaches_emergency_and_emergency_only_leads_to_aborted():
    schedule, kind_of = _schedule()
    states, _ = machine_definition(trial_nodes(schedule, kind_of))
    for leaf in _leaf_states(states):
        if leaf in (ABORTED, COMPLETED):
            continue
        model = RunModel()
        build_machine(schedule, model, kind_of, initial=leaf)
        model.emergency()
        assert model.state == EMERGENCY, leaf
        model.halt()
        assert model.state == ABORTED


def test_final_states_accept_no_more_events():
    model = RunModel()
    schedule, kind_of = _schedule("calibrate_q0.yaml")
    build_machine(schedule, model, kind_of, initial=COMPLETED)
    with pytest.raises(MachineError):
        model.emergency()


def test_a_user_study_trial_walks_ready_running_questions_then_the_next_trial():
    schedule, kind_of = _schedule("user_study.yaml")
    changes = []
    model = RunModel(lambda a, b, e: changes.append((a, b, e)))
    build_machine(schedule, model, kind_of)
    model.go()
    assert model.state == "calibrate_q0.t01.ready"
    model.begin()
    model.finish()
    assert model.state == "user_study.t02.ready"
    model.begin()
    model.finish()
    assert model.state == "user_study.t02.questions"
    model.answered()
    assert model.state == "user_study.t03.ready"
    assert [e for *_, e in changes] == ["go", "begin", "finish", "begin", "finish", "answered"]


def test_a_suspended_trial_is_redone_only_after_retry():
    model = RunModel()
    schedule, kind_of = _schedule("step.yaml")
    build_machine(schedule, model, kind_of)
    model.go()
    model.begin()
    model.suspend()
    assert model.state.endswith(".suspended")
    with pytest.raises(MachineError):
        model.finish()
    model.retry()
    assert model.state.endswith(".ready")


def test_the_machine_is_queued_and_has_no_auto_transitions():
    model = RunModel()
    schedule, kind_of = _schedule("step.yaml")
    machine = build_machine(schedule, model, kind_of)
    assert machine.has_queue
    assert not hasattr(model, "to_completed")


@pytest.mark.parametrize("fmt", ["mermaid", "dot"])
@pytest.mark.parametrize("protocol", PROTOCOLS, ids=lambda p: p.stem)
def test_diagram_prints_every_phase_and_the_emergency_state(protocol, fmt):
    out = io.StringIO()
    with redirect_stdout(out):
        assert handshake(["diagram", str(protocol), "--format", fmt]) == 0
    text = out.getvalue()
    assert "emergency" in text and "aborted" in text and "completed" in text
    for phase in load_protocol(protocol).phases:
        assert phase.name in text
    assert ("stateDiagram" in text) if fmt == "mermaid" else text.lstrip().startswith("digraph")


def test_diagram_of_a_bad_protocol_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nphases: []\n")
    assert handshake(["diagram", str(bad)]) == 2
    assert "bad.yaml:" in capsys.readouterr().err
