"""Fault injection for emulated ports: ``fault://NAME`` wraps another port URL and breaks it
on command (a test handle) or on a schedule (times on the rig's clock).

    plan = FaultPlan("qbsim://rig?id=1", clock)
    register("hand", plan)              # now serial_for_url("fault://hand") is the hand's port
    plan.at(2.0, plan.vanish)           # at t = 2 s on the clock the cable is pulled
    plan.silence(); plan.recover()      # or drive it by hand from a test

Faults: ``vanish`` (every call raises, reopening fails until ``replug``), ``silence`` (the
device's output is swallowed while the port stays open; with ``block=True`` a read waits its
full timeout, as a real port does when nothing comes), ``corrupt`` (bit flips in what is read,
for ``seconds`` of clock time, then clean again). ``tap`` keeps every write with its
``time.perf_counter()`` stamp, so a bench can see when a command reached the wire.

Physics faults (a current over the limit, a participant squeezing too hard) wrap the physics
instead: :class:`OverCurrent`, :class:`Squeeze`.
"""

from __future__ import annotations

import random
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from hardware.base import Clock


@dataclass(frozen=True, slots=True)
class TapEntry:
    """One write that reached (or tried to reach) the wire."""

    perf_s: float  # time.perf_counter() when the write was made
    data: bytes
    delivered: bool  # False when the fault swallowed it (a vanished port)


class FaultPlan:
    """How a wrapped port misbehaves; shared by every port opened on ``fault://NAME``."""

    def __init__(self, inner_url: str, clock: Clock, *, seed: int = 0,
                 tap_size: int = 100_000) -> None:
        self.inner_url = inner_url
        self.clock = clock
        self.vanished = False
        self.silent = False
        self.block = False
        self.flip_rate = 0.0
        self.corrupt_until: float | None = None
        self.tap: deque[TapEntry] = deque(maxlen=tap_size)
        self.opens = 0
        self.on_write: Callable[[bytes, float], None] | None = None
        self._rng = random.Random(seed)
        self._schedule: list[tuple[float, Callable[[], None]]] = []
        self._lock = threading.Lock()

    # -- faults -------------------------------------------------------------------------------
    def vanish(self) -> None:
        """The cable is pulled: every call on an open port fails, and reopening fails."""
        self.vanished = True

    def replug(self) -> None:
        """The cable is back: the next open works (ports opened before stay dead)."""
        self.vanished = False

    def silence(self, block: bool = False) -> None:
        """The device stops sending; the port stays open. ``block``: reads wait their timeout."""
        self.silent, self.block = True, block

    def corrupt(self, seconds: float, flip_rate: float = 0.02) -> None:
        """Flip bits in ``flip_rate`` of the bytes read, for ``seconds`` of clock time."""
        self.flip_rate = flip_rate
        self.corrupt_until = self.clock.now() + seconds

    def recover(self) -> None:
        """Every fault off (a vanished port needs a reopen as well)."""
        self.silent = self.block = False
        self.vanished = False
        self.corrupt_until = None

    def at(self, t: float, action: Callable[[], None]) -> None:
        """Run ``action`` the first time the port is used at or after ``t`` on the clock."""
        with self._lock:
            self._schedule.append((t, action))
            self._schedule.sort(key=lambda item: item[0])

    # -- used by the port ---------------------------------------------------------------------
    def tick(self) -> None:
        """Fire scheduled actions that are due."""
        if not self._schedule:
            return
        now = self.clock.now()
        due: list[Callable[[], None]] = []
        with self._lock:
            while self._schedule and self._schedule[0][0] <= now:
                due.append(self._schedule.pop(0)[1])
        for action in due:
            action()

    def mangle(self, data: bytes) -> bytes:
        """``data`` with bits flipped while a corruption window is open."""
        until = self.corrupt_until
        if not data or until is None:
            return data
        if self.clock.now() >= until:
            self.corrupt_until = None
            return data
        out = bytearray(data)
        for i in range(len(out)):
            if self._rng.random() < self.flip_rate:
                out[i] ^= 1 << self._rng.randrange(8)
        return bytes(out)

    def record(self, data: bytes, delivered: bool) -> None:
        """Keep a write in the tap (and tell ``on_write``, for benches)."""
        now = time.perf_counter()
        self.tap.append(TapEntry(now, bytes(data), delivered))
        if self.on_write is not None:
            self.on_write(bytes(data), now)


_PLANS: dict[str, FaultPlan] = {}
_LOCK = threading.Lock()


def register(name: str, plan: FaultPlan) -> str:
    """Make ``plan`` reachable as ``fault://name``; returns that URL."""
    with _LOCK:
        _PLANS[name] = plan
    return f"fault://{name}"


def unregister(name: str) -> None:
    """Forget a plan."""
    with _LOCK:
        _PLANS.pop(name, None)


def lookup(name: str) -> FaultPlan:
    """The plan registered as ``name`` (KeyError with the known names otherwise)."""
    with _LOCK:
        try:
            return _PLANS[name]
        except KeyError:
            raise KeyError(f"no fault plan named {name!r} (known: {sorted(_PLANS)})") from None


# -- physics faults ---------------------------------------------------------------------------
class OverCurrent:
    """Hand physics whose motor current reads ``current_ma`` from ``t_from`` on (a jammed
    tendon, a finger caught): the emulator reports it through the real codec."""

    def __init__(self, physics: object, t_from: float, current_ma: int) -> None:
        self._physics = physics
        self.t_from = t_from
        self.current_ma = current_ma

    def __getattr__(self, name: str) -> object:
        return getattr(self._physics, name)

    def measure(self, t: float) -> tuple[int, int]:
        """The wrapped (q_output, current), the current replaced once the fault is on."""
        q, current = self._physics.measure(t)  # type: ignore[attr-defined]
        return (q, self.current_ma) if t >= self.t_from else (q, current)


class Squeeze:
    """Sensor physics reading ``counts`` on every channel from ``t_from`` on (a participant
    squeezing far harder than the protocol allows)."""

    def __init__(self, physics: object, t_from: float, counts: tuple[int, ...]) -> None:
        self._physics = physics
        self.t_from = t_from
        self.counts = counts

    def __getattr__(self, name: str) -> object:
        return getattr(self._physics, name)

    def adc_counts(self, t: float) -> tuple[int, ...]:
        """The wrapped counts, replaced once the fault is on."""
        if t >= self.t_from:
            return self.counts
        return self._physics.adc_counts(t)  # type: ignore[attr-defined]
