"""The simulated population lands in the thesis's bands (6.1, 4.2-4.3.3): one fixed seed at
CI size (6 participants, all doing every phase; every band's half-width, and every ratio
band's log, times sqrt(3)), on the full study and on the user study alone (what `handshake
study power` simulates; it has no step, pseudorandom or delay trials, so those bands are not
judged there). bench/population.py measures the same bands over full-size studies."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from orchestrator.protocol import load_protocol
from orchestrator.simulation import bands
from orchestrator.simulation.fast_study import StudyDesign, analyse, simulate

ROOT = Path(__file__).resolve().parents[1]
SEED = 7
WIDEN = math.sqrt(3.0)
PROTOCOLS = ("full_study", "user_study")
# the bands of trials the user study does not have
NOT_IN_USER_STUDY = ("step:", "pseudorandom:", "preferred delay")


@pytest.fixture(scope="module", params=PROTOCOLS)
def figures(request):
    protocol = load_protocol(ROOT / "protocols" / f"{request.param}.yaml")
    runs = simulate(protocol, StudyDesign(6, 6), SEED)  # the protocol's 5 repeats
    return request.param, bands.figures(analyse(runs))


@pytest.mark.parametrize("band", bands.BANDS, ids=lambda b: b.name)
def test_the_study_falls_in_the_band(figures, band):
    protocol, figs = figures
    if protocol == "user_study" and band.name.startswith(NOT_IN_USER_STUDY):
        assert figs.get(band.name) is None, f"{band.name}: measured without its trials"
        return
    value = figs[band.name]
    assert band.contains(value, WIDEN), f"{protocol}: {band.name}: {value} outside " \
                                        f"{band.describe()} (widened x{WIDEN:.2f})"
