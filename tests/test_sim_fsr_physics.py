"""The inverse sensor chain: simulated palm forces come back out of the orchestrator's forward
chain (ADC -> gram-force -> x = g1 + g2 -> cubic -> F_h) as the same forces."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.fsr.model import THESIS_FORCE_MAP, THESIS_FSR_CUBIC, FsrConversion, OriginCubic
from hardware.sim.fsr_physics import InverseFsrChain, LoadCell, TabulatedInverse
from orchestrator.control.sensor_chain import SensorChain

CHAIN = SensorChain()
INVERSE = InverseFsrChain(FsrConversion(), THESIS_FSR_CUBIC)
FORCE_MAP_TABLE = TabulatedInverse(THESIS_FORCE_MAP, 19000.0, 1.0)


def forward_by_hand(counts: tuple[int, int, int]) -> float:
    """The forward chain written out from docs/model.md (per-sensor conversion), independent
    of SensorChain."""
    conv = FsrConversion()
    return THESIS_FSR_CUBIC(conv.gram_force(counts[0]) + conv.gram_force(counts[1]))


@settings(max_examples=300, deadline=None)
@given(
    F=st.floats(2.0, 40.0),
    share1=st.floats(0.35, 0.75),
    share3=st.floats(0.1, 0.3),
)
def test_forward_chain_recovers_palm_force_within_two_percent_from_2_to_40_N(F, share1, share3):
    counts = INVERSE.counts(F, share1, share3)
    assert CHAIN.evaluate(counts).F_h == pytest.approx(F, rel=0.02)
    assert forward_by_hand(counts) == pytest.approx(F, rel=0.02)


def test_recovery_error_shrinks_as_force_grows_because_adc_steps_are_finer_in_gram_terms():
    def worst(lo: float, hi: float) -> float:
        fs = [lo + (hi - lo) * i / 200 for i in range(201)]
        return max(abs(CHAIN.evaluate(INVERSE.counts(f, 0.55, 0.2)).F_h / f - 1) for f in fs)

    assert worst(20.0, 40.0) < worst(2.0, 4.0) < 0.02


def test_unloaded_palm_reads_zero_counts_and_no_contact():
    assert INVERSE.counts(0.0, 0.55, 0.2) == (0, 0, 0)
    assert not CHAIN.evaluate((0, 0, 0)).contact


def test_estimate_is_exact_below_the_first_saturation_and_flat_once_both_sensors_saturate():
    share1 = 0.55
    f_sat = INVERSE.saturation_force(share1)
    assert 45.0 < f_sat < 60.0  # each FSR 402 saturates; ~55 N of F_h with the default shares
    below = CHAIN.evaluate(INVERSE.counts(0.98 * f_sat, share1, 0.2)).F_h
    assert below == pytest.approx(0.98 * f_sat, rel=0.02)
    assert CHAIN.evaluate(INVERSE.counts(1.1 * f_sat, share1, 0.2)).F_h < 1.1 * f_sat * 0.97
    ceiling = THESIS_FSR_CUBIC(2 * INVERSE.saturation_gf)  # both sensors clipped: ~61 N
    above = [CHAIN.evaluate(INVERSE.counts(k * ceiling, share1, 0.2)).F_h for k in (1.3, 3.0)]
    assert above[0] == above[1] == pytest.approx(ceiling, rel=0.01)


def test_fsr3_is_a_contact_sensor_outside_the_force_sum():
    with_fsr3 = INVERSE.counts(10.0, 0.55, 0.3)
    without = (with_fsr3[0], with_fsr3[1], 0)
    assert CHAIN.evaluate(with_fsr3).F_h == CHAIN.evaluate(without).F_h
    assert CHAIN.evaluate((0, 0, with_fsr3[2])).contact


@settings(max_examples=200, deadline=None)
@given(y=st.floats(0.0, 19000.0))
def test_tabulated_inverse_of_force_map_agrees_with_the_iterative_inverse(y):
    assert FORCE_MAP_TABLE(y) == pytest.approx(THESIS_FORCE_MAP.inverse(y, hi=300.0), abs=1e-3)


def test_tabulated_inverse_beyond_its_table_still_inverts():
    table = TabulatedInverse(THESIS_FSR_CUBIC, 10.0, 0.01)
    x = table(50.0)
    assert THESIS_FSR_CUBIC(x) == pytest.approx(50.0, rel=1e-6)


def test_tabulated_inverse_refuses_a_map_that_turns_back_or_never_gets_there():
    with pytest.raises(ValueError, match="not increasing"):
        TabulatedInverse(OriginCubic(1.0, -6.0, 10.0), 50.0, 0.1)  # dips on [1.2, 2.8]
    with pytest.raises(ValueError, match="never reaches"):
        TabulatedInverse(OriginCubic(0.0, -1.0, 10.0), 30.0, 0.1)  # tops out at 25


def test_load_cell_counts_round_trip_and_clip_at_full_scale():
    cell = LoadCell(newton_per_count=0.1)
    assert cell.force(cell.counts(23.4)) == pytest.approx(23.4, abs=0.05)
    assert cell.counts(500.0) == 1023
    assert cell.counts(-3.0) == 0
    noisy = LoadCell(newton_per_count=0.1, noise_counts=2.0)
    rng = random.Random(1)
    readings = {noisy.counts(20.0, rng) for _ in range(50)}
    assert len(readings) > 1 and all(190 <= c <= 210 for c in readings)


def test_the_count_table_gives_the_conversions_own_counts_bit_for_bit() -> None:
    import math
    import random

    from hardware.fsr.model import FsrConversion
    from hardware.sim.fsr_physics import StepTable

    exact = FsrConversion().counts_for_gram_force
    table = StepTable(exact, 1e-6, 1600.0)
    assert table.monotone
    rng = random.Random(7)
    grams = [rng.uniform(1e-6, 1600.0) for _ in range(20_000)]
    grams += [1e-6 + rng.random() ** 8 * 10 for _ in range(5_000)]  # near the noise floor
    for th in table.thresholds:  # each step, and the floats on either side of it
        grams += [g for g in (math.nextafter(th, 0.0), th, math.nextafter(th, 2e3))
                  if 1e-6 <= g <= 1600.0]
    assert [table(g) for g in grams] == [exact(g) for g in grams]
    chain = InverseFsrChain(FsrConversion(), THESIS_FSR_CUBIC, tabulated=True)
    for f in (0.0, 1e-9, 0.3, 2.0, 17.5, 61.0, 149.0):
        x = chain.x_of_force(f)
        assert chain.counts(f, 0.55, 0.2) == (
            (0, 0, 0) if f <= 0 else tuple(exact(min(s * x, 1600.0)) for s in (0.55, 0.45, 0.2)))


def test_a_conversion_whose_inverse_falls_is_not_tabulated() -> None:
    from hardware.sim.fsr_physics import StepTable

    table = StepTable(lambda x: 5 if x < 1.0 else 3, 0.5, 2.0)
    assert not table.monotone
