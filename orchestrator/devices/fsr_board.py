"""The built-in force-sensor kind ``fsr_board``: the Arduino board streaming three FSRs (and
optionally a load cell) as framed ADC counts (hardware/fsr/driver.py; docs/protocol-fsr.md),
with the FSR chain as its model (the maker's conversion per sensor, then the calibrated cubic)."""

from __future__ import annotations

from hardware.fsr.model import RM_OHM, THESIS_FSR_CUBIC, FsrConversion
from orchestrator.api import Clock, Emulator, ForceModel, ForceSensor, Param, SensorKind, Settings
from orchestrator.devices.settings import number, numbers, settings_for, whole

SETTINGS = (
    Param("serial speed", unit="baud", name="baudrate", default=115200, minimum=1200),
    Param("the rate the board streams at", unit="Hz", name="rate_hz", default=100.0, above=0,
          maximum=10_000),
    Param("analog channels the board streams: 3 FSRs, or 3 FSRs and a load cell",
          name="channels", default=3, minimum=3, maximum=4),
)
MODEL_PARAMS = (
    Param("the voltage divider's resistor of each FSR", unit="ohm", name="rm_ohm",
          default=RM_OHM, above=0),
    Param("ADC counts below which a sensor reads zero", name="noise_counts",
          default=FsrConversion().noise_counts,
          minimum=0, maximum=1023),
    Param("the cubic from the gram-force sum of FSR1 and FSR2 to F_h, a3 a2 a1",
          name="cubic", default=(THESIS_FSR_CUBIC.a3, THESIS_FSR_CUBIC.a2, THESIS_FSR_CUBIC.a1)),
)


def _settings(given: Settings) -> Settings:
    return settings_for(SETTINGS, given, "force sensor 'fsr_board'")


def _open(url: str, clock: Clock, settings: Settings) -> ForceSensor:
    from hardware.fsr.driver import FsrBoard

    s = _settings(settings)
    return FsrBoard(url, clock=clock, baudrate=whole(s, "baudrate"),
                    rate_hz=number(s, "rate_hz"), channels=whole(s, "channels"))


def _model(calibration: Settings, contact_threshold_n: float) -> ForceModel:
    from hardware.fsr.model import OriginCubic
    from orchestrator.control.sensor_chain import SensorChain

    c = settings_for(MODEL_PARAMS, calibration, "force sensor 'fsr_board' model")
    a3, a2, a1 = numbers(c, "cubic")
    return SensorChain(FsrConversion(rm_ohm=number(c, "rm_ohm"),
                                     noise_counts=whole(c, "noise_counts")),
                       OriginCubic(a3, a2, a1), contact_threshold_n=contact_threshold_n)


def _channels(settings: Settings) -> int:
    return whole(_settings(settings), "channels")


def _register() -> None:
    from hardware.urls import register

    register()  # fsrsim://, qbsim:// and the fault:// drills


def _sim_url(world: str, settings: Settings) -> str:
    s = _settings(settings)
    return f"fsrsim://{world}?rate={number(s, 'rate_hz'):g}&channels={whole(s, 'channels')}"


KIND = SensorKind(
    name="fsr_board",
    description="Arduino FSR board: three FSRs (and a load cell) as framed ADC counts",
    open=_open,
    model=_model,
    emulator=Emulator(register=_register, sim_url=_sim_url,
                      command=("orchestrator", "emulate", "fsr-board")),
    channels=_channels,
    reports="counts",
    settings=SETTINGS,
    model_params=MODEL_PARAMS,
)
