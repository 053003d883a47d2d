"""The chapter-2/5 equations against the thesis's numbers: FSR chain, force map, controllers."""

from __future__ import annotations

import math

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from hardware.fsr.model import THESIS_FORCE_MAP, FsrConversion, OriginCubic
from orchestrator.control.controllers import (
    PRESETS,
    Controller,
    ProportionalController,
    controller_from_spec,
)
from orchestrator.control.force_map import ForceMap
from orchestrator.control.sensor_chain import SensorChain

counts = st.integers(min_value=0, max_value=1023)


def test_chain_reads_zero_and_no_contact_at_rest():
    r = SensorChain().evaluate((0, 0, 0))
    assert r.F_h == 0.0 and r.fsr_n == (0.0, 0.0, 0.0) and not r.contact


def test_chain_applies_maker_conversion_then_thesis_cubic():
    conv = FsrConversion()
    g1, g2 = conv.gram_force(536), conv.gram_force(254)
    x = g1 + g2
    expected = 2.86e-9 * x**3 - 1.85e-5 * x**2 + 0.049 * x  # (2.6)
    r = SensorChain().evaluate((536, 254, 0, 999))  # 4th channel (load cell) is ignored
    assert r.F_h == pytest.approx(expected, rel=1e-12)
    assert r.fsr_n[0] / r.fsr_n[1] == pytest.approx(g1 / g2)


@given(counts, counts, counts)
@example(194, 529, 0)  # a rounding tie that no choice of FSR2 alone can fix
def test_chain_fsr1_plus_fsr2_is_exactly_f_h(a, b, c):
    r = SensorChain().evaluate((a, b, c))
    assert r.fsr_n[0] + r.fsr_n[1] == r.F_h
    assert r.F_h >= 0.0


def test_contact_is_any_single_sensor_at_threshold():
    chain = SensorChain(contact_threshold_n=0.1)
    # FSR3 alone triggers contact (2.1) though it does not count in F_h.
    lone3 = next(c for c in range(4, 1024) if chain.evaluate((0, 0, c)).fsr_n[2] >= 0.1)
    r = chain.evaluate((0, 0, lone3))
    assert r.contact and r.F_h == 0.0
    assert not chain.evaluate((0, 0, lone3 - 1)).contact
    assert not SensorChain(contact_threshold_n=50.0).evaluate((0, 0, lone3)).contact


def test_chain_refuses_short_samples_and_bad_threshold():
    with pytest.raises(ValueError, match="3 FSR channels"):
        SensorChain().evaluate((1, 2))
    with pytest.raises(ValueError, match="threshold"):
        SensorChain(contact_threshold_n=0.0)


def test_force_map_is_thesis_cubic_shifted_by_q0():
    fm = ForceMap()
    F = 17.4
    assert fm.q_ref(F, 9000) == pytest.approx(9000 + 0.02 * F**3 - 2.86 * F**2 + 157.2 * F)
    assert fm.q_ref(0.0, 9000) == 9000
    assert fm.q_ref(-5.0, 9000) == 9000
    assert fm.force(8000, 9000) == 0.0 and fm.force(9000, 9000) == 0.0


@given(st.floats(min_value=0.0, max_value=60.0), st.floats(min_value=0, max_value=15000))
def test_force_map_round_trip_exact_to_a_micronewton(F_r, q0):
    fm = ForceMap()
    assert abs(fm.force(fm.q_ref(F_r, q0), q0) - F_r) <= 1e-6


def test_force_map_refuses_a_map_that_is_not_increasing():
    with pytest.raises(ValueError, match="not strictly increasing on \\[0, 60\\] N"):
        ForceMap(OriginCubic(0.0, -3.0, 157.2), 60.0)  # peaks at 26.2 N
    with pytest.raises(ValueError, match="not strictly increasing"):
        ForceMap(OriginCubic(0.0, 0.0, -1.0))
    ForceMap(OriginCubic(0.0, -3.0, 157.2), 20.0)  # fine on a narrower range


def test_thesis_map_derivative_has_no_real_root():
    a3, a2, a1 = THESIS_FORCE_MAP.a3, THESIS_FORCE_MAP.a2, THESIS_FORCE_MAP.a1
    assert (2 * a2) ** 2 - 4 * (3 * a3) * a1 < 0  # (4.6) strictly increasing for all F_r


def test_presets_carry_the_thesis_numbers():
    assert PRESETS["C1"].target(12.0) == 12.0  # (5.2)
    assert PRESETS["C2"].target(12.0) == 17.4  # (5.3)
    assert PRESETS["C3"].target(3.0) == 34.2  # (5.4)
    for F_h in (0.0, 5.0, 20.0, 33.3):
        assert PRESETS["C4"].target(F_h) == pytest.approx(17.4 / 2 + F_h / 2)  # (5.7)
        assert PRESETS["C5"].target(F_h) == pytest.approx(34.2 / 2 + F_h / 2)  # (5.9)
    p = PRESETS["P"]
    assert isinstance(p, ProportionalController) and p.q_ref(40.0) == pytest.approx(19000)


def test_controller_from_spec_accepts_preset_weights_or_k():
    c4 = controller_from_spec("C4", {"preset": "C4"})
    assert (c4.w, c4.F_int) == (0.5, 17.4)
    c = controller_from_spec("mine", {"w": 0.25, "F_int": 10})
    assert isinstance(c, Controller) and c.target(20.0) == pytest.approx(12.5)
    k = controller_from_spec("Pk", {"k": 300})
    assert isinstance(k, ProportionalController) and k.k == 300
    with pytest.raises(ValueError, match="unknown preset 'C9'"):
        controller_from_spec("x", {"preset": "C9"})
    with pytest.raises(ValueError, match="expected"):
        controller_from_spec("x", {"w": 0.5})
    with pytest.raises(ValueError, match="w must be in"):
        controller_from_spec("x", {"w": 1.5, "F_int": 3})
    assert math.isclose(PRESETS["C4"].w + (1 - PRESETS["C4"].w), 1.0)
