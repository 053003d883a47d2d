"""The small typed interfaces the orchestrator depends on, and the errors devices raise.

A hand and a sensor board each have an explicit lifecycle::

    created --connect()--> connected --activate()--> active --deactivate()--> connected
    any --close()--> closed

Every error names the device and the port so the operator knows which cable to check.
"""

from __future__ import annotations

import errno
from dataclasses import dataclass
from typing import NamedTuple, Protocol, runtime_checkable


@runtime_checkable
class Clock(Protocol):
    """The one clock: monotonic seconds. Implementations live in ``hardware.clock``."""

    def now(self) -> float:
        """Seconds on a monotonic time line."""
        ...

    def sleep_until(self, deadline: float) -> None:
        """Block (real clock) or jump (virtual clock) until ``now() >= deadline``."""
        ...

    @property
    def is_virtual(self) -> bool:
        """True when time only moves when somebody sleeps on it (dry runs)."""
        ...


class DeviceError(Exception):
    """A device failed; the message names the device, the port and how to check it."""

    def __init__(self, device: str, port: str, message: str) -> None:
        self.device = device
        self.port = port
        self.detail = message
        super().__init__(f"{device} on {port}: {message}")


# the way out of EBUSY on open (docs/hardware.md, "Reconnecting to an emulator")
BUSY = ("another program holds the port exclusively (a qbrobotics tool, a serial monitor, "
        "another session): close it and retry; an emulated port (`handshake emulate`) lets "
        "the next client in a few milliseconds after the last one closed, so retry after a "
        "short pause")


def open_advice(exc: BaseException, otherwise: str) -> str:
    """What to do about a port that did not open: ``BUSY`` for EBUSY, else ``otherwise``."""
    return BUSY if getattr(exc, "errno", None) == errno.EBUSY else otherwise


class DeviceTimeoutError(DeviceError):
    """The device did not answer within its timeout (after the retries)."""


class DeviceLostError(DeviceError):
    """The port vanished or closed under us (cable pulled, emulator gone)."""


class UnsupportedDeviceError(DeviceError):
    """The device answers but is not one this program may drive (e.g. a two-motor hand)."""


class FrameError(ValueError):
    """A codec could not decode bytes into a frame (bad checksum, bad length, ...)."""


DEVICE_Q_MAX = 19000
"""The SoftHand's closure limit (thesis 2.2) in wire ticks: its factory position limit
(parameter 11) and the highest reference any part of the project sends. The one place this
number is written."""

MOTOR_TOP_SPEED_TICKS_PER_S = 20000.0
"""The motor's top closing speed: the full closure in just under a second. The emulated
motor moves no faster, and the safety envelope's rate limit is bounded by it (a command ramp
the motor cannot follow only lets q_ref run ahead of the hand)."""


@dataclass(frozen=True, slots=True)
class HandLimits:
    """Position limits as read from the device (parameter 11), in wire ticks, and its motor
    current limit (parameter 13) in mA when it reports one."""

    q_min: int = 0
    q_max: int = DEVICE_Q_MAX
    current_ma: int | None = None


class MotorState(NamedTuple):
    """One motor of a hand with several: its position (wire ticks), its current (mA) and the
    reference last sent to it (wire ticks)."""

    position: int
    current_ma: int
    reference: int


@dataclass(frozen=True, slots=True)
class HandState:
    """One reading of the hand: measured closure, motor current, when it was read. A hand
    with several motors gives each motor's state in ``motors`` (empty for a one-motor hand)
    and the current of largest magnitude in ``current_ma``, so a trip on it covers them all."""

    q_output: int
    current_ma: int
    host_time: float
    motors: tuple[MotorState, ...] = ()


@dataclass(frozen=True, slots=True)
class SensorSample:
    """One frame from a force sensor. ``raw`` holds one int per channel: for the FSR board
    (``reports="counts"``) the ADC counts (0..1023) of FSR1, FSR2, FSR3 and, when it streams
    it, the load cell; for a sensor with ``reports="newtons"``, millinewtons."""

    raw: tuple[int, ...]
    seq: int
    board_time_us: int
    host_time: float  # when the frame arrived
    # when the board took it, on the host clock: the board's time through the clock fit
    # (hardware.clock_fit); None from a source that does not fit one
    sample_time: float | None = None

    @property
    def t_sample(self) -> float:
        """The sample's time on the host clock: the fitted sample time, else the arrival."""
        return self.host_time if self.sample_time is None else self.sample_time


class ForceReading(NamedTuple):
    """One sample through a sensor's model: the three force columns of the trial file in
    newtons (FSR1, FSR2, FSR3; a single-channel sensor fills the first, zeros the rest), the
    human force ``F_h`` and contact. A NamedTuple: one is made every tick."""

    fsr_n: tuple[float, float, float]
    F_h: float
    contact: bool


@dataclass(frozen=True, slots=True)
class BoardStats:
    """Counters the watchdog and the operator display read."""

    frames: int = 0
    dropped: int = 0  # sequence gaps
    corrupt: int = 0  # frames with a bad checksum or shape, never passed on


@runtime_checkable
class Hand(Protocol):
    """A robot hand as the run sees it: one closure in wire ticks (``q_ref`` commanded,
    ``q_output`` measured). A hand with several motors maps the closure onto them itself."""

    device: str
    port: str

    def connect(self) -> None: ...
    def activate(self) -> None: ...
    def set_reference(self, q_ref: int) -> None: ...
    def read_state(self) -> HandState: ...
    def open(self) -> None:
        """Command the hand open now. Safe to call from any thread, at any time."""
        ...

    def deactivate(self) -> None: ...
    @property
    def limits(self) -> HandLimits:
        """The limits read from the device at connect."""
        ...

    def close(self) -> None: ...


@runtime_checkable
class SensorBoard(Protocol):
    """A force sensor as the run sees it: frames stamped with the device's own time (the
    public API calls it ``orchestrator.api.ForceSensor``)."""

    device: str
    port: str

    def connect(self) -> None: ...
    def poll(self) -> None:
        """Parse whatever bytes are waiting, without blocking (used on the virtual clock)."""
        ...

    def latest(self) -> SensorSample | None: ...
    @property
    def rate_hz(self) -> float: ...
    def heartbeat_age(self) -> float:
        """Seconds since the last good frame arrived (inf before the first)."""
        ...

    @property
    def stats(self) -> BoardStats: ...
    def close(self) -> None: ...


class HandPhysics(Protocol):
    """What a SoftHand emulator drives: the motor and whatever is in the hand."""

    def set_reference(self, q_ref: int, t: float) -> None:
        """The reference the device's position controller now follows (already clamped)."""
        ...

    def measure(self, t: float) -> tuple[int, int]:
        """(q_output ticks, motor current mA) at time ``t``."""
        ...


class SensorPhysics(Protocol):
    """What a sensor-board emulator samples: the ADC counts of its channels."""

    def adc_counts(self, t: float) -> tuple[int, ...]:
        """ADC counts (0..1023) of A0.. at time ``t``."""
        ...
