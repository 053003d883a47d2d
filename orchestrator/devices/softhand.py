"""The built-in hand kind ``softhand``: a qbrobotics SoftHand (Research) on the legacy
protocol (hardware/qb/driver.py; docs/protocol-qb.md)."""

from __future__ import annotations

from orchestrator.api import Clock, Emulator, GuardianOpen, Hand, HandKind, Param, Settings
from orchestrator.devices.settings import number, settings_for, whole

SETTINGS = (
    Param("device id on the qbrobotics bus", name="id", default=1, minimum=1, maximum=128),
    Param("serial speed", unit="baud", name="baudrate", default=2_000_000, minimum=1200),
    Param("how long a request waits for its reply", unit="s", name="timeout_s", default=0.05,
          above=0, maximum=10),
    Param("times a request is sent again after no reply", name="retries", default=2,
          minimum=0, maximum=20),
)


def _settings(given: Settings) -> Settings:
    return settings_for(SETTINGS, given, "hand driver 'softhand'")


def _open(url: str, clock: Clock, settings: Settings) -> Hand:
    from hardware.qb.driver import SoftHand

    s = _settings(settings)
    return SoftHand(url, clock=clock, device_id=whole(s, "id"), baudrate=whole(s, "baudrate"),
                    timeout_s=number(s, "timeout_s"), retries=whole(s, "retries"))


def _guardian_open(settings: Settings) -> GuardianOpen:
    """The resync zeros and SET_INPUTS(0, 0) once, then SET_INPUTS(0, 0) again and again."""
    from hardware.qb import codec

    device_id = whole(_settings(settings), "id")
    return GuardianOpen(first=codec.open_burst(device_id),
                        repeat=codec.set_inputs(0, 0, device_id))


def _register() -> None:
    from hardware.urls import register

    register()  # qbsim://, fsrsim:// and the fault:// drills


def _sim_url(world: str, settings: Settings) -> str:
    return f"qbsim://{world}?id={whole(_settings(settings), 'id')}"


KIND = HandKind(
    name="softhand",
    description="qbrobotics SoftHand (Research), legacy protocol over USB serial",
    open=_open,
    guardian_open=_guardian_open,
    emulator=Emulator(register=_register, sim_url=_sim_url,
                      command=("orchestrator", "emulate", "qb-hand")),
    settings=SETTINGS,
)
