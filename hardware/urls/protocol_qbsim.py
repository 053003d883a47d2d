"""pyserial URL handler ``qbsim://[NAME][?id=1&q_max=19000&speed=20000&wiretap=PATH&firmware=6
&serial=N&acks=firmware&device=softhand]``: an in-process SoftHand.

``device=softhand2`` serves a SoftHand 2 Motors instead (:mod:`hardware.qb.softhand2_emulator`):
its two motors drive the rig's one closure; it answers as the 7.x firmware with its type in
the ping unless ``firmware=6`` is given (``q_max`` and ``speed`` are the one-motor hand's).

``qbsim://NAME`` answers from the rig registered as NAME in :mod:`hardware.sim.registry`
(its ``hand`` physics and its ``clock``); the device state (activation, references,
parameters) lives as long as the rig, so closing and reopening the port is like replugging
the USB cable of a powered hand. ``qbsim://`` with no name is a fresh standalone hand on
wall time. Replies are ready as soon as the request is written; ``read`` returns what is
there and never waits (nothing else can arrive, and a virtual clock would never move).

``firmware=7`` answers as the 7.x firmware, whose ping carries ``serial=N``; ``acks=qbapi``
ACKs every parameter write and shapes every ACK as qbrobotics' qbAPI v6.1.0 expects
(:mod:`hardware.qb.emulator`). ``wiretap=PATH`` (URL-quoted) appends one
``<monotonic_ns> <hex>`` line per frame the device receives while this port is open
(:mod:`hardware.qb.wiretap`); without it nothing is stamped.
"""

from __future__ import annotations

import threading

from serial.serialutil import PortNotOpenError, SerialException

from hardware.base import DEVICE_Q_MAX
from hardware.qb import firmware
from hardware.qb.emulator import QbDeviceEmulator
from hardware.qb.wiretap import WireTap
from hardware.sim import registry
from hardware.sim.standalone import standalone_hand, standalone_softhand2
from hardware.sim.two_motors import softhand2_for
from hardware.urls.common import InProcessPort, split_url

_EMULATORS: dict[tuple[str, int, str], tuple[registry.SimRig, QbDeviceEmulator]] = {}
_EMULATORS_LOCK = threading.Lock()


_USAGE = ("expected qbsim://[NAME][?id=N&q_max=TICKS&speed=TICKS_PER_S&wiretap=PATH"
          "&firmware=6|7&serial=N&acks=firmware|qbapi&device=softhand|softhand2]")
DEVICES = ("softhand", "softhand2")


def _options(url: str) -> tuple[str, dict[str, str]]:
    return split_url(url, "qbsim", ("id", "q_max", "speed", "wiretap", "firmware",
                                   "serial", "acks", "device"), _USAGE)


def emulator_for(url: str) -> QbDeviceEmulator:
    """The device behind a ``qbsim://`` URL (shared per rig and id; tests inspect it)."""
    name, opts = _options(url)
    try:
        device_id = int(opts.get("id", 1))
        q_max = int(opts.get("q_max", DEVICE_Q_MAX))
        speed = float(opts["speed"]) if "speed" in opts else None
        device = opts.get("device", "softhand")
        if device not in DEVICES:
            raise ValueError(f"device={device!r} is not one of {', '.join(DEVICES)}")
        fw = int(opts.get("firmware", 7 if device == "softhand2" else 6))
        serial = firmware.check_serial_number(int(opts["serial"])) if "serial" in opts else None
        acks = opts.get("acks", "firmware")
        if not name and device == "softhand2":
            return standalone_softhand2(device_id, firmware=fw, serial_number=serial, acks=acks)
        if not name:
            return standalone_hand(device_id, q_max, speed, firmware=fw, serial_number=serial,
                                   acks=acks)
    except ValueError as exc:  # the emulator says what is wrong with its settings
        raise SerialException(f"{_USAGE}: {exc} in {url!r}") from None
    rig = registry.lookup(name)
    if rig.hand is None:
        raise SerialException(f"{url}: rig {name!r} has no hand physics")
    with _EMULATORS_LOCK:
        known = _EMULATORS.get((name, device_id, device))
        if known is not None and known[0] is rig:
            return known[1]
        try:
            if device == "softhand2":
                emu: QbDeviceEmulator = softhand2_for(rig.hand, rig.clock, device_id,
                                                      firmware=fw, serial_number=serial,
                                                      acks=acks)
            else:
                emu = QbDeviceEmulator(rig.hand, rig.clock, device_id=device_id,
                                       q_limits=(0, q_max), firmware=fw, serial_number=serial,
                                       acks=acks)
        except ValueError as exc:
            raise SerialException(f"{_USAGE}: {exc} in {url!r}") from None
        _EMULATORS[(name, device_id, device)] = (rig, emu)
        return emu


class Serial(InProcessPort):
    """An emulated SoftHand port (see the module docstring)."""

    def open(self) -> None:
        """Find the device behind the URL and start with empty buffers."""
        url = self._check_can_open()
        self.emulator = emulator_for(url)
        self._tap: WireTap | None = None
        path = _options(url)[1].get("wiretap")
        if path:
            self._tap = WireTap(path)
            self.emulator.tap = self._tap
        self._rx = bytearray()
        self._lock = threading.Lock()
        self.is_open = True

    def close(self) -> None:
        """Close the port (the device keeps its state)."""
        self.is_open = False
        self._close_guardian_pipe()
        tap, self._tap = getattr(self, "_tap", None), None
        if tap is not None:
            if self.emulator.tap is tap:
                self.emulator.tap = None
            tap.close()

    def from_url(self, url: str) -> str:
        """Validate the URL (pyserial calls this through ``serial_for_url``)."""
        _options(url)
        return url

    @property
    def in_waiting(self) -> int:
        """Reply bytes ready to read."""
        if not self.is_open:
            raise PortNotOpenError()
        return len(self._rx)

    def read(self, size: int = 1) -> bytes:
        """Up to ``size`` reply bytes, at once (never blocks)."""
        if not self.is_open:
            raise PortNotOpenError()
        with self._lock:
            rx = self._rx
            if len(rx) <= size:  # the usual read: the whole reply
                data = bytes(rx)
                rx.clear()
            else:
                data = bytes(rx[:size])
                del rx[:size]
        return data

    def _deliver(self, data: bytes) -> int:
        """Hand the bytes to the device; its reply is readable when this returns."""
        answer = self.emulator.feed(data)
        if answer:
            with self._lock:
                self._rx += answer
        return len(data)

    def reset_input_buffer(self) -> None:
        """Drop unread reply bytes."""
        if not self.is_open:
            raise PortNotOpenError()
        with self._lock:
            self._rx.clear()

    def reset_output_buffer(self) -> None:
        """Nothing is ever pending on the way out."""
        if not self.is_open:
            raise PortNotOpenError()

    @property
    def out_waiting(self) -> int:
        """Always 0: writes are delivered at once."""
        return 0
