"""The simulated population lands in the thesis's bands (6.1, 4.2-4.3.3): one fixed seed at
CI size (6 participants, all doing every phase; every band's half-width, and every ratio
band's log, times sqrt(3)). bench/population.py measures the same bands over 20 full-size
studies."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from orchestrator.population import bands
from orchestrator.population.study import StudyDesign, analyse, simulate
from orchestrator.protocol import load_protocol

ROOT = Path(__file__).resolve().parents[1]
SEED = 7
WIDEN = math.sqrt(3.0)


@pytest.fixture(scope="module")
def figures():
    protocol = load_protocol(ROOT / "protocols" / "full_study.yaml")
    runs = simulate(protocol, StudyDesign(6, 6), SEED)  # the protocol's 5 repeats
    return bands.figures(analyse(runs))


@pytest.mark.parametrize("band", bands.BANDS, ids=lambda b: b.name)
def test_the_study_falls_in_the_band(figures, band):
    value = figures[band.name]
    assert band.contains(value, WIDEN), f"{band.name}: {value} outside {band.describe()} " \
                                        f"(widened x{WIDEN:.2f})"
