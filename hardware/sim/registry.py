"""Simulated rigs, found by name from pyserial URLs.

``serial.serial_for_url("qbsim://NAME?id=1")`` and ``serial.serial_for_url("fsrsim://NAME")``
give in-process emulated ports whose device emulators are driven by the physics registered
here under ``NAME``, once ``hardware.urls.register()`` has taught pyserial those schemes
(importing this module changes nothing in pyserial). The production drivers talk to those
ports byte for byte, so a dry run exercises the real codecs and drivers.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import serial

from hardware.base import Clock, HandPhysics, SensorPhysics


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
