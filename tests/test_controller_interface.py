"""The controller interface: what a controller sees each tick, and that whatever it returns
passes the envelope — a bad number or an exception becomes a trip, never a command."""

from __future__ import annotations

import math

import pytest

from hardware.base import HandLimits
from orchestrator.control.controllers import (
    PRESETS,
    ControllerInputs,
    ControllerType,
    controller_from_spec,
)
from orchestrator.control.force_map import ForceMap
from orchestrator.control.modes import Command, ControllerMode, TickInputs
from orchestrator.control.safety import SafetyEnvelope, SafetyLimits


def _inp(t: float, contact: bool = True, F_h: float = 10.0) -> TickInputs:
    return TickInputs(t, None, (0.0, 0.0, 0.0), F_h, F_h, contact, 9000, 100)


class Recorder:
    """A controller that returns a given value and keeps what it saw."""

    returns = "force"
    uses_q0 = True

    def __init__(self, value: float | Exception) -> None:
        self.name = "R"
        self.value = value
        self.seen: list[tuple[float, float, int, float]] = []

    def step(self, inp: ControllerInputs) -> float:
        self.seen.append((inp.F_h_delayed, inp.t_contact_s, inp.q_output, inp.q0))
        if isinstance(self.value, Exception):
            raise self.value
        return self.value


def test_a_controller_sees_delayed_force_closure_q0_and_time_since_this_contact() -> None:
    c = Recorder(5.0)
    mode = ControllerMode(c, ForceMap(), q0=9500)
    for t, contact in [(0.0, False), (1.0, True), (1.25, True), (1.5, False), (2.0, True)]:
        mode.step(_inp(t, contact))
    assert c.seen == [(10.0, 0.0, 9000, 9500.0), (10.0, 0.25, 9000, 9500.0),
                      (10.0, 0.0, 9000, 9500.0)]


def test_out_of_contact_the_hand_goes_back_to_its_waiting_closure() -> None:
    mode = ControllerMode(Recorder(5.0), ForceMap(), q0=9500, waiting_q=2000)
    assert mode.step(_inp(0.0, contact=False)) == Command(2000.0)


@pytest.mark.parametrize("value, why", [
    (math.nan, "returned F_r = nan"), (math.inf, "returned F_r = inf"),
    (-3.0, "returned F_r = -3.0"), (500.0, "returned F_r = 500.0; allowed: 0 to 80 N"),
    (ValueError("oops"), "raised ValueError: oops"),
])
def test_a_bad_output_becomes_a_fault_the_envelope_trips_on(value, why) -> None:
    mode = ControllerMode(Recorder(value), ForceMap(), q0=9500, f_limit_n=80.0)
    cmd = mode.step(_inp(1.0))
    assert cmd.q_ref == 0.0 and cmd.fault is not None and why in cmd.fault
    env = SafetyEnvelope(SafetyLimits(), HandLimits())
    assert env.command(Command(12000.0), 0.0) >= 0  # armed, a good command goes out
    assert env.command(cmd, 0.01) == 0
    assert env.tripped is not None and why in env.tripped.reason
    assert env.command(Command(12000.0), 0.02) == 0  # latched


def test_a_good_force_goes_through_the_force_map_from_q0() -> None:
    fm = ForceMap()
    cmd = ControllerMode(PRESETS["C4"], fm, q0=9500).step(_inp(1.0, F_h=20.0))
    assert cmd.fault is None and cmd.F_r == pytest.approx(18.7)
    assert cmd.q_ref == pytest.approx(fm.q_ref(18.7, 9500))


def test_p_returns_a_closure_and_saturates_at_the_closure_limit() -> None:
    mode = ControllerMode(PRESETS["P"], ForceMap(), q0=0, q_max=15000)
    assert mode.step(_inp(1.0, F_h=10.0)).q_ref == pytest.approx(4750.0)
    assert mode.step(_inp(1.1, F_h=60.0)) == Command(15000.0)


def test_controllers_are_built_from_each_yaml_shape_and_from_a_named_type() -> None:
    assert controller_from_spec("x", {"preset": "C2"}).step(ControllerInputs()) == 17.4
    assert controller_from_spec("x", {"type": "family", "w": 1, "F_int": 0}).returns == "force"
    assert controller_from_spec("x", {"k": 100}).returns == "closure"
    double = ControllerType("double", "2 F_h", {}, lambda n, p: type(
        "D", (), {"name": n, "returns": "force", "uses_q0": True,
                  "step": lambda self, i: 2 * i.F_h_delayed})())
    c = controller_from_spec("d", {"type": "double"}, {"double": double})
    assert c.step(ControllerInputs(F_h_delayed=3.0)) == 6.0
    with pytest.raises(ValueError, match="unknown type 'triple'"):
        controller_from_spec("t", {"type": "triple"}, {"double": double})
