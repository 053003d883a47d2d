"""The delay line under jittered, late and out-of-order samples, and the control modes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from orchestrator.control.controllers import PRESETS
from orchestrator.control.delay import DelayLine
from orchestrator.control.force_map import ForceMap
from orchestrator.control.modes import ControllerMode, HoldPosition, OpenHand, Ramp, TickInputs


def test_delay_reads_zero_before_any_sample_then_holds():
    d = DelayLine(0.12)
    assert d.value_at(5.0) == 0.0
    d.push(1.0, 7.0)
    assert d.value_at(1.1) == 0.0
    assert d.value_at(1.12) == 7.0
    assert d.value_at(100.0) == 7.0


@given(
    st.lists(st.floats(min_value=1e-4, max_value=0.02), min_size=5, max_size=200),
    st.floats(min_value=0.0, max_value=0.5),
    st.randoms(use_true_random=False),
)
def test_delay_matches_reference_under_jitter_and_reordering(gaps, tau, rnd):
    times = np.cumsum(gaps)
    samples = [(float(t), float(i)) for i, t in enumerate(times)]
    shuffled = samples[:]
    rnd.shuffle(shuffled)  # arrivals late and out of order
    d = DelayLine(tau)
    for t, v in shuffled:
        d.push(t, v)
    for q in np.linspace(0.0, float(times[-1]) + tau + 0.1, 50):
        seen = [v for t, v in samples if t <= q - tau]
        want = max(seen) if seen else 0.0  # values increase with time: latest == max
        assert d.value_at(float(q)) == want


def test_delay_tau_can_change_live_and_history_is_bounded():
    d = DelayLine(0.0, history_s=1.0)
    for i in range(5000):
        d.push(i * 0.001, float(i))
    assert d.value_at(4.999) == 4999.0
    d.tau_s = 0.5
    assert d.value_at(4.999) == pytest.approx(4499.0)
    assert len(d) < 1200
    with pytest.raises(ValueError):
        d.tau_s = -0.1
    with pytest.raises(ValueError):
        d.tau_s = 2.0


def _inp(t=0.0, F_h=0.0, F_h_delayed=0.0, contact=False):
    return TickInputs(t, None, (0.0, 0.0, 0.0), F_h, F_h_delayed, contact, 0, 0)


def test_open_hold_and_ramp():
    assert OpenHand().step(_inp()).q_ref == 0.0
    assert HoldPosition(8000).step(_inp()).q_ref == 8000.0
    r = Ramp(0, 10000, 1000, t0=2.0)
    assert r.step(_inp(t=1.0)).q_ref == 0.0
    assert r.step(_inp(t=3.5)).q_ref == 1500.0
    assert r.step(_inp(t=20.0)).q_ref == 10000.0 and r.finished(20.0)
    down = Ramp(5000, 1000, 1000, t0=0.0)
    assert down.position(1.0) == 4000.0 and down.position(9.0) == 1000.0


def test_controller_mode_uses_delayed_force_and_waits_out_of_contact():
    fm = ForceMap()
    m = ControllerMode(PRESETS["C4"], fm, q0=10000, waiting_q=2000)
    cmd = m.step(_inp(F_h=30.0, F_h_delayed=10.0, contact=True))
    assert cmd.F_r == pytest.approx(13.7)
    assert cmd.q_ref == pytest.approx(fm.q_ref(13.7, 10000))
    out = m.step(_inp(F_h=30.0, F_h_delayed=10.0, contact=False))
    assert out.q_ref == 2000 and out.F_r is None
    p = ControllerMode(PRESETS["P"], fm, q0=10000).step(_inp(F_h_delayed=20.0, contact=True))
    assert p.q_ref == pytest.approx(9500) and p.F_r is None
