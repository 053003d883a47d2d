"""The device interfaces a hand or force-sensor plug-in implements (docs/devices.md).

A device package registers a :class:`HandKind` or a :class:`SensorKind` under the
``handshake.hands`` or ``handshake.sensors`` entry-point group. The kind names its driver
(``open``: a port URL, the one clock and the rig's driver settings give a device that is not
connected yet), the settings it takes (declared once, as :class:`Param`), its emulator (so the
device can be dry-run) and, for a hand, the bytes the guardian writes to open it.

Lifecycle, the same for every device::

    created --connect()--> connected --activate()--> active --deactivate()--> connected
    any --close()--> closed

(a force sensor has no activate/deactivate). Errors are :class:`DeviceError` and its two
subclasses: :class:`DeviceTimeoutError` when the device does not answer in time, and
:class:`DeviceLostError` when the port vanishes.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

from hardware.base import (
    BoardStats,
    Clock,
    DeviceError,
    DeviceLostError,
    DeviceTimeoutError,
    ForceReading,
    Hand,
    HandLimits,
    HandState,
    SensorSample,
)
from hardware.base import SensorBoard as ForceSensor  # one definition: the loop's
from orchestrator.api.kind import API_VERSION
from orchestrator.api.params import JSON, Param

__all__ = [
    "BoardStats", "Clock", "DeviceError", "DeviceLostError", "DeviceTimeoutError",
    "Emulator", "ForceModel", "ForceReading", "ForceSensor", "GuardianOpen", "Hand",
    "HandKind", "HandLimits", "HandState", "SensorKind", "SensorSample", "Settings",
]

Settings = Mapping[str, JSON]
"""A device's driver settings (or its sensor model's calibration), as the rig profile gives
them after the kind's declared :class:`Param` defaults and checks were applied."""


@dataclass(frozen=True, slots=True)
class GuardianOpen:
    """What the guardian writes on the hand's port when it acts (docs/safety.md): ``first``
    once (bytes that bring the device's receiver back to a frame start, then the open
    command), then ``repeat`` every 10 ms until the run ends. The guardian imports nothing of
    the device's package: these bytes are all it knows of the device."""

    first: bytes
    repeat: bytes


@dataclass(frozen=True, slots=True)
class Emulator:
    """How a device is dry-run.

    - ``register()`` teaches pyserial the URL scheme of the in-process emulator (idempotent);
    - ``sim_url(world, settings)`` is the URL of the in-process emulated device that samples the
      simulated world registered under the name ``world`` (a dry run's rig);
    - ``command`` is the arguments of ``python -m`` that serve the device on a pty in a
      process of its own and print the pty's path as the first line on stdout (the built-in
      hand: ``("orchestrator", "emulate", "qb-hand")``); ``handshake emulate NAME`` runs it for
      a plug-in device. Empty when the package ships no such emulator.
    """

    register: Callable[[], None]
    sim_url: Callable[[str, Settings], str]
    command: tuple[str, ...] = ()


class ForceModel(Protocol):
    """A sensor's model from raw sample values to newtons and contact. Pure: no I/O."""

    def evaluate(self, raw: Sequence[int]) -> ForceReading: ...


@dataclass(frozen=True, slots=True)
class HandKind:
    """A hand driver a rig profile can name (``devices: hand: {driver: NAME}``)."""

    name: str
    description: str
    open: Callable[[str, Clock, Settings], Hand]
    guardian_open: Callable[[Settings], GuardianOpen]
    emulator: Emulator
    settings: tuple[Param, ...] = ()
    motors: int = 1
    requires_api: str = API_VERSION


@dataclass(frozen=True, slots=True)
class SensorKind:
    """A force-sensor driver a rig profile can name (``devices: sensors: {driver: NAME}``).

    ``channels`` is how many force channels the sensor gives with these settings (a phase
    that needs more is refused at validate time); ``reports`` says whether its raw values
    are ADC counts (a model such as the FSR cubic turns them into newtons) or already
    force (``"newtons"``: raw values are millinewtons). ``model`` builds the :class:`ForceModel`
    from the rig's calibration of the sensor (its ``calibration: sensor_model:`` mapping, after
    ``model_params`` were applied) and the contact threshold in newtons. ``rate_hz`` is the
    frame rate in Hz the sensor streams at with these settings (validate checks the sensor
    watchdog against it); left out, it is the ``rate_hz`` setting (see :meth:`frame_rate`)."""

    name: str
    description: str
    open: Callable[[str, Clock, Settings], ForceSensor]
    model: Callable[[Settings, float], ForceModel]
    emulator: Emulator
    channels: Callable[[Settings], int]
    reports: Literal["counts", "newtons"] = "counts"
    settings: tuple[Param, ...] = ()
    model_params: tuple[Param, ...] = ()
    requires_api: str = API_VERSION
    rate_hz: Callable[[Settings], float] | None = None

    def frame_rate(self, settings: Settings) -> float | None:
        """Frames per second with ``settings`` (the declared defaults filled in): the kind's
        ``rate_hz``, else its ``rate_hz`` setting; None when neither says."""
        full = {**{p.name: p.default for p in self.settings}, **settings}
        if self.rate_hz is not None:
            return float(self.rate_hz(full))
        value = full.get("rate_hz")
        return float(value) if isinstance(value, int | float) else None
