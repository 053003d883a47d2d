"""The load cell's model: millinewtons -> F_h in newtons in the first force column, the two
others 0, contact at the threshold, the rig's tare and scale applied."""

from __future__ import annotations

import pytest
from handshake_loadcell_board.kind import KIND
from handshake_loadcell_board.model import LoadCellModel

from orchestrator.api import ForceReading


def test_millinewtons_become_newtons_in_the_first_column_only() -> None:
    reading = KIND.model({}, 0.1).evaluate((2500,))
    assert reading == ForceReading((2.5, 0.0, 0.0), 2.5, True)


def test_contact_starts_at_the_threshold() -> None:
    model = KIND.model({}, 0.25)
    assert not model.evaluate((249,)).contact
    assert model.evaluate((250,)).contact


def test_the_rigs_tare_and_scale_correct_the_boards_newtons() -> None:
    model = KIND.model({"tare_n": 0.2, "scale": 1.1, "source": {"file": "cal.json"}}, 0.1)
    reading = model.evaluate((1200,))
    assert reading.F_h == pytest.approx(1.1 * (1.2 - 0.2))
    assert reading.fsr_n == (reading.F_h, 0.0, 0.0)
    below = model.evaluate((150,))  # under the tare: noise around zero, never a pull
    assert below == ForceReading((0.0, 0.0, 0.0), 0.0, False)


@pytest.mark.parametrize("calibration, message", [
    ({"cubic": [1, 2, 3]}, "unknown setting"),
    ({"scale": 0}, "scale=0; allowed: above 0"),
    ({"tare_n": "zero"}, "is not a number"),
])
def test_a_calibration_the_model_does_not_take_is_refused_saying_what_is_allowed(
        calibration: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        KIND.model(calibration, 0.1)  # type: ignore[arg-type]


def test_a_sample_without_its_channel_is_refused_and_the_runs_zero_row_reads_zero() -> None:
    with pytest.raises(ValueError, match="one channel"):
        LoadCellModel().evaluate(())
    assert LoadCellModel().evaluate((0, 0, 0)) == ForceReading((0.0, 0.0, 0.0), 0.0, False)


def test_the_kind_says_one_channel_in_newtons() -> None:
    assert KIND.channels({}) == 1 and KIND.reports == "newtons"
    assert KIND.name == "loadcell_board"
    assert {p.name for p in KIND.model_params} == {"tare_n", "scale"}
