"""The devices a run uses: which hand and force-sensor kinds, on which ports, with which
settings and sensor calibration, and opening them through their kinds.

:func:`rig_devices` is the one place that says where that choice comes from (the rig
profile's ``devices:`` and ``calibration: sensor_model:`` with the layers applied,
``rigfile.layers``; a protocol never put on a rig: its ``hardware:`` and ``calibration:``,
whose drivers are ``softhand`` and ``fsr_board``); everything else — the real rig, the
simulated rig, the guardian's bytes, the sensor model — asks it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from orchestrator.api import JSON, Clock, ForceModel, ForceSensor, GuardianOpen, Hand
from orchestrator.devices import HAND_WHAT, SENSOR_WHAT, device_registry
from orchestrator.devices.hooks import kind_call
from orchestrator.devices.settings import settings_for

DEFAULT_HAND = "softhand"
DEFAULT_SENSOR = "fsr_board"


@dataclass(frozen=True)
class RigDevices:
    """The hand and the force sensor a run uses, as kinds, ports and settings."""

    hand_kind: str
    hand_url: str
    hand_settings: dict[str, JSON]
    sensor_kind: str
    sensor_url: str
    sensor_settings: dict[str, JSON]
    sensor_model: dict[str, JSON] = field(default_factory=dict)  # calibration: sensor_model
    contact_threshold_n: float = 0.1


def rig_devices(protocol: Any) -> RigDevices:
    """The devices of ``protocol``'s rig: the rig profile's as layered, else its own
    ``hardware:`` and ``calibration:``."""
    if getattr(protocol, "devices", None) is not None:
        return protocol.devices  # type: ignore[no-any-return]
    hw, cal = protocol.hardware, protocol.calibration
    return RigDevices(
        hand_kind=DEFAULT_HAND, hand_url=hw.hand.url,
        hand_settings={"id": hw.hand.id, "baudrate": hw.hand.baudrate,
                       "timeout_s": hw.hand.timeout_s, "retries": hw.hand.retries},
        sensor_kind=DEFAULT_SENSOR, sensor_url=hw.sensors.url,
        sensor_settings={"baudrate": hw.sensors.baudrate, "rate_hz": hw.sensors.rate_hz,
                         "channels": hw.sensors.channels},
        sensor_model={"rm_ohm": cal.fsr.rm_ohm, "noise_counts": cal.fsr.noise_counts,
                      "cubic": list(cal.fsr.cubic)},
        contact_threshold_n=cal.contact_threshold_n)


def open_rig_devices(hand_kind: str, hand_url: str, hand_settings: dict[str, JSON],
                     sensor_kind: str, sensor_url: str, sensor_settings: dict[str, JSON],
                     clock: Clock) -> tuple[Hand, ForceSensor]:
    """The hand and the sensor through their kinds' ``open`` (nothing is connected yet).

    Each kind's emulator is registered first, so a port may name an emulated device or a
    ``fault://`` drill. An unknown kind or a bad setting is a ``ValueError`` saying so."""
    reg = device_registry()
    try:
        hk, sk = reg.hand(hand_kind), reg.sensor(sensor_kind)
    except KeyError as exc:
        raise ValueError(exc.args[0]) from None
    hs = settings_for(hk.settings, hand_settings, f"hand driver '{hand_kind}'")
    ss = settings_for(sk.settings, sensor_settings, f"force sensor '{sensor_kind}'")
    kind_call(HAND_WHAT, hand_kind, "emulator.register()", hk.emulator.register)
    kind_call(SENSOR_WHAT, sensor_kind, "emulator.register()", sk.emulator.register)
    return (kind_call(HAND_WHAT, hand_kind, "open()", hk.open, hand_url, clock, hs),
            kind_call(SENSOR_WHAT, sensor_kind, "open()", sk.open, sensor_url, clock, ss))


def guardian_open(devices: RigDevices) -> GuardianOpen:
    """The bytes the guardian writes to open the rig's hand."""
    kind = device_registry().hand(devices.hand_kind)
    settings = settings_for(kind.settings, devices.hand_settings,
                            f"hand driver '{devices.hand_kind}'")
    return kind_call(HAND_WHAT, devices.hand_kind, "guardian_open()", kind.guardian_open,
                     settings)


def force_model(devices: RigDevices) -> ForceModel:
    """The rig's sensor model: raw sample values -> newtons and contact."""
    kind = device_registry().sensor(devices.sensor_kind)
    calibration = settings_for(kind.model_params, devices.sensor_model,
                               f"force sensor '{devices.sensor_kind}' model")
    return kind_call(SENSOR_WHAT, devices.sensor_kind, "model()", kind.model, calibration,
                     devices.contact_threshold_n)


def sensor_channels(kind_name: str, settings: dict[str, JSON]) -> int:
    """How many force channels the sensor kind ``kind_name`` gives with ``settings``."""
    kind = device_registry().sensor(kind_name)
    return int(kind_call(SENSOR_WHAT, kind_name, "channels()", kind.channels, settings))
