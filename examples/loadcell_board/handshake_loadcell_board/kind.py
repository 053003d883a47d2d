"""The sensor kind ``loadcell_board``: what a rig profile names (``driver: loadcell_board``)
and what handshake finds through the ``handshake.sensors`` entry point."""

from __future__ import annotations

import urllib.parse

from handshake_loadcell_board import urls
from handshake_loadcell_board.driver import LoadCellBoard
from handshake_loadcell_board.model import MODEL_PARAMS, model_from
from handshake_loadcell_board.settings import numbers_for
from orchestrator.api import Clock, Emulator, ForceModel, Param, SensorKind, Settings

NAME = "loadcell_board"

SETTINGS = (
    Param("the board's serial speed (the sketch's Serial.begin)", unit="baud", name="baudrate",
          default=115200, minimum=1200, maximum=2_000_000),
    Param("the HX711's sample rate, set by its RATE pin: 10 or 80", unit="Hz", name="rate_hz",
          default=80, minimum=10, maximum=80),
    Param("how long connect() waits for the board's banner", unit="s",
          name="banner_timeout_s", default=2.0, above=0, maximum=10),
)


def _settings(given: Settings) -> dict[str, float]:
    s = numbers_for(SETTINGS, given, f"force sensor '{NAME}'")
    if s["rate_hz"] not in (10, 80):
        raise ValueError(f"force sensor '{NAME}': rate_hz={s['rate_hz']:g}; allowed: 10 or 80 "
                         "(the HX711's RATE pin)")
    return s


def open_board(port: str, clock: Clock, settings: Settings) -> LoadCellBoard:
    """The driver for ``port`` with the rig's settings (not connected yet)."""
    s = _settings(settings)
    return LoadCellBoard(port, clock=clock, baudrate=int(s["baudrate"]),
                         rate_hz=int(s["rate_hz"]), banner_timeout_s=s["banner_timeout_s"])


def sim_url(world: str, settings: Settings) -> str:
    """The in-process emulated board sampling the simulated world ``world``."""
    rate = int(_settings(settings)["rate_hz"])
    return f"loadcellsim://{urllib.parse.quote(world, safe='')}?rate={rate}"


def model(calibration: Settings, contact_threshold_n: float) -> ForceModel:
    """The load cell's model from the rig's ``calibration: sensor_model:``."""
    return model_from(calibration, contact_threshold_n)


KIND = SensorKind(
    name=NAME,
    description="an HX711 load cell on an Arduino, reporting millinewtons with the board's "
                "own microsecond time",
    open=open_board,
    model=model,
    emulator=Emulator(register=urls.register, sim_url=sim_url,
                      command=("handshake_loadcell_board.emulate",)),
    channels=lambda settings: 1,
    reports="newtons",
    settings=SETTINGS,
    model_params=MODEL_PARAMS,
)
