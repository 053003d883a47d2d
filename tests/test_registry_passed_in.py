"""The registry is loaded once by a command and passed down; each phase's kind is resolved
when the protocol is built and carried by the Protocol, so no later stage looks it up again."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import orchestrator.protocol.registry as registry_module
from orchestrator.protocol import load_protocol
from orchestrator.protocol.registry import build_registry
from orchestrator.protocol.schedule import build_schedule
from orchestrator.run.machine import RunModel, build_machine

ROOT = Path(__file__).resolve().parents[1]
PROTOCOLS = ROOT / "protocols"
# where the process's registry may be fetched: the commands (which load it once) and the
# registry module itself (its compatibility path for scripts on the older signatures)
ALLOWED = ("orchestrator/commands/", "orchestrator/cli.py", "orchestrator/protocol/registry.py")


def _global_calls(path: Path) -> list[int]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name | ast.Attribute):
            name = node.func.id if isinstance(node.func, ast.Name) else node.func.attr
            if name == "registry" and not node.args and not node.keywords:
                lines.append(node.lineno)
        if (isinstance(node, ast.ImportFrom) and node.module == "orchestrator.protocol.registry"
                and any(a.name == "registry" for a in node.names)):
            lines.append(node.lineno)
    return lines


def test_no_core_module_fetches_the_global_registry():
    found = []
    for path in sorted((ROOT / "orchestrator").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith(ALLOWED):
            continue
        found += [f"{rel}:{line}" for line in _global_calls(path)]
    assert found == [], "the core must take the registry it is given: " + ", ".join(found)


def test_the_protocol_carries_each_phase_kind_resolved_from_the_registry_it_was_given():
    reg = build_registry(entry_points=False)
    protocol = load_protocol(PROTOCOLS / "full_study.yaml", reg)
    assert protocol.plugins is reg
    assert len(protocol.kinds) == len(protocol.phases)
    for phase, kind in zip(protocol.phases, protocol.kinds, strict=True):
        assert kind is reg.phases[phase.kind]
        assert protocol.kind_of(phase.name) is kind


def test_schedule_and_machine_are_built_without_the_process_registry(monkeypatch):
    reg = build_registry(entry_points=False)
    protocol = load_protocol(PROTOCOLS / "user_study.yaml", reg)

    def refused() -> None:
        raise AssertionError("a stage fetched the process's registry")

    monkeypatch.setattr(registry_module, "registry", refused)
    schedule = build_schedule(protocol, "P01")
    model = RunModel()
    build_machine(schedule.trials, model, protocol.kind_of)
    model.go()
    for _ in schedule.trials:  # the user study's trials ask their kind's questionnaire
        model.begin()
        model.finish()
        if model.state.endswith(".questions"):
            break
    assert model.state.endswith(".questions")


def test_a_protocol_built_without_a_registry_says_so():
    protocol = load_protocol(PROTOCOLS / "step.yaml")
    from dataclasses import replace

    bare = replace(protocol, registry=None)
    with pytest.raises(ValueError, match="without a registry"):
        _ = bare.plugins
