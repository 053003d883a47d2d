"""The conformance kit's sensor fuzz is reproducible from its seed: the fuzzed stream is a
pure function of the seed and the device's clean bytes (fixed chunks in a fixed order), so
the same seed gives the same bytes and the same verdict whatever the port's timing."""

from __future__ import annotations

from orchestrator.api._kit_ports import FuzzStats, fuzz_script
from orchestrator.api.testing import check_sensor
from orchestrator.devices import fsr_board

CLEAN = bytes(range(256)) * 4


def test_the_same_seed_gives_the_same_fuzzed_bytes_and_another_seed_other_bytes() -> None:
    a, b = fuzz_script(7, CLEAN), fuzz_script(7, CLEAN)
    assert a == b
    assert fuzz_script(8, CLEAN) != a
    stats = FuzzStats()
    fuzz_script(7, CLEAN, stats=stats)
    assert stats.mutated > 0 and stats.injected > 0  # it does fuzz


def test_the_kit_fuzz_names_the_seed_and_mutates_the_stream() -> None:
    figures = check_sensor(fsr_board.KIND, {}, checks=["fuzz"], seed=3)
    assert figures["fuzz_mutated"] > 0 and figures["fuzz_injected"] > 0, figures
