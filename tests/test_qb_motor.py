"""The motor plant: P control at bounded speed on a fixed grid, lazy and deterministic."""

from __future__ import annotations

import numpy as np
import pytest

from hardware.sim.motor import MotorPlant


def test_a_step_becomes_a_ramp_at_the_speed_bound() -> None:
    m = MotorPlant(speed_ticks_per_s=10000, kp=40)
    m.set_reference(15000, 0.0)
    # far from the target the speed saturates: 10000 ticks/s
    assert m.position(0.5) == pytest.approx(5000, abs=5)
    assert m.velocity(0.5) == pytest.approx(10000)


def test_the_end_of_the_move_is_exponential_and_settles_exactly() -> None:
    m = MotorPlant(speed_ticks_per_s=10000, kp=40)
    m.set_reference(15000, 0.0)
    e1 = 15000 - m.position(1.5)  # the ramp ends at e = speed/kp = 250, t = 1.475
    e2 = 15000 - m.position(1.5 + 1 / 40)
    assert 0 < e2 < e1
    assert e2 / e1 == pytest.approx(np.exp(-1), rel=0.05)  # time constant 1/kp
    assert m.position(3.0) == 15000


def test_never_overshoots_and_never_leaves_the_travel() -> None:
    m = MotorPlant(q_max=19000)
    m.set_reference(25000, 0.0)
    qs = [m.position(t) for t in np.arange(0.0, 2.0, 0.003)]
    assert max(qs) == 19000
    assert all(b >= a for a, b in zip(qs, qs[1:], strict=False))


def test_lazy_integration_equals_small_steps() -> None:
    a, b = MotorPlant(), MotorPlant()
    a.set_reference(12000, 0.0)
    b.set_reference(12000, 0.0)
    for t in np.arange(0.0, 0.3, 0.0005):
        b.position(float(t))
    assert a.position(0.3) == b.position(0.3)


def test_same_calls_same_numbers() -> None:
    def run() -> list[tuple[int, int]]:
        m = MotorPlant(load=lambda q, t: max(0.0, (q - 9000) * 0.01))
        out = []
        for k in range(400):
            t = k * 0.001
            if k % 50 == 0:
                m.set_reference((k * 397) % 19000, t)
            out.append(m.measure(t))
        return out

    assert run() == run()


def test_time_never_goes_backwards() -> None:
    m = MotorPlant()
    m.set_reference(10000, 0.0)
    q = m.position(0.2)
    assert m.position(0.1) == q


def test_current_is_idle_plus_force_plus_motion_up_to_the_limit() -> None:
    force = {"n": 0.0}
    m = MotorPlant(
        current_idle_ma=40, ma_per_newton=8, ma_per_tick_per_s=0.0, load=lambda q, t: force["n"]
    )
    assert m.measure(0.0)[1] == 40
    force["n"] = 25.0
    assert m.measure(0.001)[1] == 240
    force["n"] = 500.0
    assert m.measure(0.002)[1] == 750  # the device's current limit


def test_disabled_motor_holds_and_draws_nothing() -> None:
    m = MotorPlant()
    m.set_reference(10000, 0.0)
    m.set_enabled(False, 0.1)
    q = m.position(0.1)
    m.set_reference(0, 0.2)
    assert m.position(1.0) == q
    assert m.measure(1.0)[1] == 0
