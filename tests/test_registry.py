"""The registry: the six thesis kinds and the built-in controller types are its first users,
and it refuses what would make a protocol ambiguous or a run unsafe."""

from __future__ import annotations

import pytest

from orchestrator.control.controllers import FAMILY
from orchestrator.phases.kind import PhaseKind
from orchestrator.protocol.registry import PluginError, build_registry


def test_the_built_ins_are_registered_in_the_thesis_order() -> None:
    reg = build_registry(entry_points=False)
    assert list(reg.phases) == ["calibrate_q0", "step", "pseudorandom", "delay_preference",
                                "fsr_calibration", "user_study"]
    assert list(reg.controllers) == ["preset", "family", "proportional"]
    assert reg.kinds("holds") == ("step", "pseudorandom")
    assert reg.kinds("handshakes") == ("user_study",)
    assert {k.package for k in reg.phases.values()} == {"handshake-orchestrator"}


def test_a_second_kind_of_the_same_name_is_refused_naming_both_packages() -> None:
    reg = build_registry(entry_points=False)
    again = type(reg.phase("step"))()
    with pytest.raises(PluginError, match="'lab'.*'step' is already defined by "
                                          "'handshake-orchestrator'"):
        reg.add_phase(again, "lab", "1")
    with pytest.raises(PluginError, match="controller type 'family' is already defined"):
        reg.add_controller(FAMILY, "lab", "1")


def test_a_kind_needs_a_name_a_schema_and_a_handler_that_starts() -> None:
    reg = build_registry(entry_points=False)
    step = reg.phase("step")

    class Nameless(PhaseKind):
        name = "Bad Name"
        handler = type(step).handler

    with pytest.raises(PluginError, match="name 'Bad Name' is not allowed"):
        reg.add_phase(Nameless, "lab", "1")
    with pytest.raises(PluginError, match="is not a PhaseKind"):
        reg.add_phase(object(), "lab", "1")
