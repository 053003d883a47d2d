"""The sensor kind ``loadcell_board``: what a rig profile names (``driver: loadcell_board``)
and what handshake finds through the ``handshake.sensors`` entry point."""

from __future__ import annotations

import urllib.parse

from orchestrator.api import Clock, Emulator, ForceModel, Param, SensorKind, Settings

from handshake_loadcell_board import urls
from handshake_loadcell_board.driver import LoadCellBoard
from handshake_loadcell_board.model import MODEL_PARAMS, model_from

NAME = "loadcell_board"

SETTINGS = (
    Param("baudrate: the board's serial speed (the sketch's Serial.begin)", unit="baud",
          minimum=1200, maximum=2_000_000),
    Param("rate_hz: the HX711's sample rate, set by its RATE pin (10 or 80)", unit="Hz",
          minimum=10, maximum=80),
    Param("banner_timeout_s: how long connect() waits for the board's banner", unit="s",
          above=0, maximum=10),
)
DEFAULTS: dict[str, int | float] = {"baudrate": 115200, "rate_hz": 80, "banner_timeout_s": 2.0}


def _number(settings: Settings, key: str) -> float:
    value = settings.get(key, DEFAULTS[key])
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{NAME} setting {key} must be a number, got {value!r}")
    return float(value)


def open_board(port: str, clock: Clock, settings: Settings) -> LoadCellBoard:
    """The driver for ``port`` with the rig's settings (not connected yet)."""
    unknown = sorted(set(settings) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"unknown {NAME} setting(s): {', '.join(unknown)} "
                         f"(known: {', '.join(DEFAULTS)})")
    rate = int(_number(settings, "rate_hz"))
    if rate not in (10, 80):
        raise ValueError(f"{NAME} rate_hz must be 10 or 80 (the HX711's RATE pin), not {rate}")
    return LoadCellBoard(port, clock=clock, baudrate=int(_number(settings, "baudrate")),
                         rate_hz=rate, banner_timeout_s=_number(settings, "banner_timeout_s"))


def sim_url(world: str, settings: Settings) -> str:
    """The in-process emulated board sampling the simulated world ``world``."""
    rate = int(_number(settings, "rate_hz"))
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
