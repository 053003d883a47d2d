"""Simulated rigs, found by name from pyserial URLs.

``serial.serial_for_url("qbsim://NAME?id=1")`` and ``serial.serial_for_url("fsrsim://NAME")``
give in-process emulated ports whose device emulators are driven by the physics registered
here under ``NAME``. The production drivers talk to those ports byte for byte, so a dry run
exercises the real codecs and drivers.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Protocol

import serial

from hardware.base import Clock


class HandPhysics(Protocol):
    """What the SoftHand emulator drives: the motor and whatever is in the hand."""

    def set_reference(self, q_ref: int, t: float) -> None:
        """The reference the device's position controller now follows (already clamped)."""
        ...

    def measure(self, t: float) -> tuple[int, int]:
        """(q_output ticks, motor current mA) at time ``t``."""
        ...


class SensorPhysics(Protocol):
    """What the sensor-board emulator samples: the ADC counts of its channels."""

    def adc_counts(self, t: float) -> tuple[int, ...]:
        """ADC counts (0..1023) of A0.. at time ``t``."""
        ...


@dataclass
class SimRig:
    """A named simulated rig: one clock, the hand's physics, the sensors' physics."""

    clock: Clock
    hand: HandPhysics | None = None
    sensors: SensorPhysics | None = None


_RIGS: dict[str, SimRig] = {}
_LOCK = threading.Lock()


def register(name: str, rig: SimRig) -> None:
    """Make ``rig`` reachable as ``qbsim://name`` and ``fsrsim://name``."""
    with _LOCK:
        _RIGS[name] = rig


def unregister(name: str) -> None:
    """Forget a rig (ports already open keep their reference)."""
    with _LOCK:
        _RIGS.pop(name, None)


def lookup(name: str) -> SimRig:
    """The rig registered under ``name``; a clear error naming the URL when there is none."""
    with _LOCK:
        try:
            return _RIGS[name]
        except KeyError:
            known = ", ".join(sorted(_RIGS)) or "none"
            raise serial.SerialException(
                f"no simulated rig named {name!r} (registered: {known}); "
                "register one with hardware.sim.registry.register()"
            ) from None


def install_url_handlers() -> None:
    """Teach pyserial the ``qbsim://`` and ``fsrsim://`` schemes (idempotent)."""
    if "hardware.urls" not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append("hardware.urls")


install_url_handlers()
