"""The sensor chain's per-count table gives what the conversion gives, for every ADC count."""

from __future__ import annotations

from hardware.fsr.model import FsrConversion
from orchestrator.control.sensor_chain import SensorChain


def test_every_count_reads_as_the_conversion_says_through_the_table_or_not() -> None:
    conversion = FsrConversion(rm_ohm=4700.0, noise_counts=5)  # not the default: no shared state
    chain = SensorChain(conversion)
    for a in range(1024):
        table = chain.evaluate((a, 0, a))  # ints in range: the table
        direct = chain.evaluate((float(a), 0.0, float(a)))  # floats: the conversion, per call
        assert table == direct
        g = conversion.gram_force(a)
        assert (table.F_h > 0.0) == (g > 0.0)


def test_counts_outside_the_adc_range_still_convert() -> None:
    chain = SensorChain()
    assert chain.evaluate((1500, 0, -3)) == chain.evaluate((1500.0, 0.0, -3.0))
