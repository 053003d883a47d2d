"""The load-cell board passes handshake's device conformance kit (orchestrator.api.testing):
the lifecycle on the in-process emulator with the model reading the world's force, then, on
its own-process emulator over a pty, silence as the timeout error, a vanished port as the lost
error, and fuzzed bytes that never crash the driver."""

from __future__ import annotations

import pytest
from handshake_loadcell_board.kind import KIND

from orchestrator.api.testing import SENSOR_CHECKS, check_sensor


@pytest.mark.parametrize("check", SENSOR_CHECKS)
def test_the_load_cell_board_conforms(check: str) -> None:
    figures = check_sensor(KIND, {"rate_hz": 80}, checks=[check])
    assert figures  # each passing check reports what it measured


def test_a_10_hz_board_conforms_too() -> None:
    check_sensor(KIND, {"rate_hz": 10}, emulator_options=("--rate", "10"),
                 checks=["lifecycle", "lost"])
