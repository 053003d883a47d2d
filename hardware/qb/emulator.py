"""A SoftHand answering byte for byte as the legacy (6.x) firmware does, or (``firmware=7``)
as the 7.x firmware's replies are expected by qbrobotics' 7.x host library: the ping carries
the serial number, GET_INFO is framed, ACKs echo the command and a parameter write is ACKed
(see :mod:`hardware.qb.firmware`). ``acks="qbapi"`` answers instead as qbrobotics' qbAPI
v6.1.0 waits to be answered: every parameter write ACKed, every ACK in the legacy form.

What the emulated hand does not do (a qbmove's commands, the SD card, the bootloader) it says
in ``log``, once per kind, and counts in ``stats.refused``; the wire gets what the firmware
sends, which for those is nothing (the bootloader request is ACKed, as the firmware does).

``QbDeviceEmulator.feed(bytes) -> bytes`` is the whole device: it parses requests with the
firmware's receive rules (docs/protocol-qb.md §2) and drives a
``hardware.base.HandPhysics`` (usually :class:`hardware.sim.motor.MotorPlant`, see
``hardware.sim.standalone``) on the clock it was given. Transports: the ``qbsim://`` pyserial
URL (in process) and :func:`serve_pty` (``handshake emulate qb-hand``, out of process).
"""

from __future__ import annotations

import os
import select
import signal
import struct
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

from hardware.base import DEVICE_Q_MAX, Clock, FrameError, HandPhysics
from hardware.pty_link import PtyLink
from hardware.pty_relay import PtyRelay
from hardware.qb import codec
from hardware.qb import firmware as _firmware7
from hardware.qb.wiretap import WireTap

FIRMWARE_NAME = "SoftHand-emulator"
FIRMWARE_VERSION = "v6.1.0-sim"
FIRMWARE_VERSIONS = {6: FIRMWARE_VERSION, 7: "v7.2.8-sim"}
STATE_ON = 0x01  # bit 0 = motor 1
ACK_STYLES = ("firmware", "qbapi")  # who the ACKs are shaped for (module docstring)
_SD_INFO_TYPES = range(2, 7)  # GET_INFO types reading a SoftHand PRO's SD card
_NOT_A_SOFTHAND_COMMAND = {
    codec.CMD_CALIBRATE: ("CALIBRATE (11)", "the qbmove's stiffness calibration; a SoftHand's "
                          "firmware ignores it, so the host gets no reply"),
    codec.CMD_GET_COUNTERS: ("GET_COUNTERS (138)", "the qbmove's counters; a SoftHand's "
                             "firmware ignores it (its usage statistics are GET_INFO type 1)"),
}


@dataclass
class EmulatorStats:
    """What the device did with the bytes it got."""

    requests: int = 0
    replies: int = 0
    ignored: int = 0  # frames for another id, unknown commands, malformed payloads
    refused: dict[str, int] = field(default_factory=dict)  # not carried out, by kind

    def summary(self) -> str:
        """One line: what was not carried out, with counts (empty if nothing)."""
        return ", ".join(f"{what} x{n}" for what, n in self.refused.items())


class QbDeviceEmulator:
    """The device side of one SoftHand on one serial line."""

    kind = "SoftHand"  # what the device is, for the emulator's first line on standard error

    def __init__(
        self,
        physics: HandPhysics,
        clock: Clock,
        device_id: int = 1,
        q_limits: tuple[int, int] = (0, DEVICE_Q_MAX),
        res: int = 3,
        *,
        use_limits: bool = True,
        current_limit_ma: int = 750,
        serial_number: int | None = None,
        firmware: int = 6,
        acks: str = "firmware",
        log: Callable[[str], None] | None = None,
    ) -> None:
        if firmware not in FIRMWARE_VERSIONS:
            raise ValueError(f"firmware must be 6 or 7, got {firmware!r}")
        if acks not in ACK_STYLES:
            raise ValueError(f"acks must be one of {', '.join(ACK_STYLES)}, got {acks!r}")
        if serial_number is not None and firmware == 6:
            raise ValueError("a serial number needs firmware 7: the 6.x ping carries none")
        self.physics = physics
        self.clock = clock
        self.device_id = device_id
        self.q_limits = (int(q_limits[0]), int(q_limits[1]))
        self.res = (res, res, res)
        self.use_limits = use_limits
        self.current_limit_ma = current_limit_ma
        self.firmware = firmware
        self.acks = acks
        self.log = log  # one line per kind of request not carried out (module docstring)
        self.position_hist = [0] * 10  # GET_INFO type 1: the positions and currents reported
        self.current_hist = [0] * 4
        if serial_number is None and firmware == 7:
            serial_number = _firmware7.DEFAULT_SERIAL_7
        if serial_number is not None:  # refused here, not at the first ping (the emulator's end)
            _firmware7.check_serial_number(serial_number)
        self.serial_number = serial_number  # the 7.x ping carries it; the legacy one does not
        self.onoff = 0
        self.refs = [0, 0]
        self.control_mode = 0  # 0 position
        self.decoder = codec.FrameDecoder(device_side=True)
        self.stats = EmulatorStats()
        self.tap: WireTap | None = None  # diagnostics: every received frame, time-stamped
        self._lock = threading.Lock()
        self._handlers = {
            codec.CMD_PING: self._ping,
            codec.CMD_SET_ZEROS: self._ack,
            codec.CMD_STORE_PARAMS: self._ack,
            codec.CMD_STORE_DEFAULT_PARAMS: self._ack,
            codec.CMD_RESTORE_PARAMS: self._ack,
            codec.CMD_INIT_MEM: self._init_mem,
            codec.CMD_BOOTLOADER: self._bootloader,
            codec.CMD_CALIBRATE: self._not_a_softhand_command,
            codec.CMD_GET_COUNTERS: self._not_a_softhand_command,
            codec.CMD_GET_INFO: self._get_info,
            codec.CMD_GET_PARAM_LIST: self._param_list,
            codec.CMD_HAND_CALIBRATE: self._hand_calibrate,
            codec.CMD_ACTIVATE: self._activate,
            codec.CMD_GET_ACTIVATE: self._get_activate,
            codec.CMD_SET_INPUTS: self._set_inputs,
            codec.CMD_GET_INPUTS: self._get_inputs,
            codec.CMD_GET_MEASUREMENTS: self._get_measurements,
            codec.CMD_GET_CURRENTS: self._get_currents,
            codec.CMD_GET_CURR_AND_MEAS: self._get_curr_and_meas,
            codec.CMD_GET_EMG: self._zeros(2),
            codec.CMD_GET_VELOCITIES: self._zeros(3),
            codec.CMD_GET_ACCEL: self._zeros(3),
            codec.CMD_GET_JOYSTICK: self._zeros(2),
            codec.CMD_SET_BAUDRATE: self._silent,
        }
        # startup activation is off on a SoftHand: the motor is unpowered until activated
        set_enabled = getattr(physics, "set_enabled", None)
        if set_enabled is not None:
            set_enabled(False, clock.now())

    @property
    def active(self) -> bool:
        """Motor 1 on."""
        return bool(self.onoff & STATE_ON)

    def feed(self, data: bytes) -> bytes:
        """Bytes in from the host -> bytes the device sends back (maybe none)."""
        tap = self.tap
        t_ns = tap.now_ns() if tap is not None else 0  # stamped on arrival, before the lock
        with self._lock:
            out: list[bytes] = []
            stats = self.stats
            for item in self.decoder.feed(data):
                if isinstance(item, codec.InfoQuery):
                    if tap is not None:
                        tap.record(t_ns, codec.INFO_QUERY)
                    out.append(self._info_text())
                    continue
                if tap is not None:
                    tap.record(t_ns, item.to_bytes())
                stats.requests += 1
                if item.device_id != self.device_id and item.device_id != codec.BROADCAST_ID:
                    stats.ignored += 1  # UNLOAD: someone else's frame
                    continue
                handler = self._handlers.get(item.command)
                if handler is None:
                    stats.ignored += 1  # unknown command: silence
                    self._refuse(f"command {item.command}", "not a command of this firmware, "
                                 "which ignores it")
                    continue
                try:
                    answer = handler(item)
                except FrameError:
                    stats.ignored += 1  # payload of the wrong size
                    continue
                if answer:
                    stats.replies += 1
                    out.append(answer)
            return b"".join(out)

    # -- physics ----------------------------------------------------------------------------

    def _measure(self) -> tuple[int, int]:
        q, i = self.physics.measure(self.clock.now())
        self._count(q, i)
        return q, i

    def _count(self, q: int, i: int) -> None:
        """Add one reported (position, current) to the usage histograms."""
        step = max(1, self.q_limits[1] // 10)
        self.position_hist[max(0, min(9, (q - 1) // step))] += 1
        self.current_hist[min(3, abs(i) // max(1, self.current_limit_ma // 4))] += 1

    def _refuse(self, what: str, why: str) -> bytes:
        """Count a request not carried out, say so in the log the first time; no reply."""
        n = self.stats.refused.get(what, 0) + 1
        self.stats.refused[what] = n
        if n == 1 and self.log is not None:
            self.log(f"{what}: {why}; not carried out (totals at exit)")
        return b""

    def _clamp(self, q: int) -> int:
        if self.use_limits and self.control_mode == 0:
            return max(self.q_limits[0], min(self.q_limits[1], q))
        return q

    # -- commands ---------------------------------------------------------------------------

    def _ping(self, frame: codec.Frame) -> bytes:
        if self.firmware == 7 and self.serial_number is not None:
            return _firmware7.ping_reply(self.serial_number, self.device_id)
        return codec.reply(codec.CMD_PING, b"", self.device_id)

    def _ok(self, frame: codec.Frame) -> bytes:
        """ACK OK in this firmware's form (``acks="qbapi"``: always the legacy one)."""
        if self.firmware == 7 and self.acks == "firmware":
            return _firmware7.ack(frame.command, True, self.device_id)
        return codec.legacy_ack(True, self.device_id)

    def _ack(self, frame: codec.Frame) -> bytes:
        return self._ok(frame)

    def _silent(self, frame: codec.Frame) -> bytes:
        return b""

    def _zeros(self, n: int):
        def handler(frame: codec.Frame) -> bytes:
            return codec.reply_int16(frame.command, (0,) * n, self.device_id)

        return handler

    def _bootloader(self, frame: codec.Frame) -> bytes:
        self._refuse("BOOTLOADER (9)", "ACKed as the firmware does, but an emulator has no "
                     "bootloader to restart into, so it carries on")
        return self._ok(frame)

    def _not_a_softhand_command(self, frame: codec.Frame) -> bytes:
        return self._refuse(*_NOT_A_SOFTHAND_COMMAND[frame.command])

    def _init_mem(self, frame: codec.Frame) -> bytes:
        self.q_limits, self.res, self.use_limits = (0, DEVICE_Q_MAX), (3, 3, 3), True
        self.current_limit_ma = 750
        return self._ok(frame)

    def _activate(self, frame: codec.Frame) -> bytes:
        if len(frame.payload) != 1:
            raise FrameError("activate takes one byte")
        state = frame.payload[0]
        t = self.clock.now()
        was_on = self.active
        self.onoff = state
        if self.active and not was_on:
            # FW: copy the measured position into the reference so the hand does not jump
            q, _ = self.physics.measure(t)
            self.refs[0] = self._clamp(q)
            set_enabled = getattr(self.physics, "set_enabled", None)
            if set_enabled is not None:
                set_enabled(True, t)
            self.physics.set_reference(self.refs[0], t)
        elif was_on and not self.active:
            set_enabled = getattr(self.physics, "set_enabled", None)
            if set_enabled is not None:
                set_enabled(False, t)
            else:  # physics without power switch: hold where it is
                self.physics.set_reference(self.physics.measure(t)[0], t)
        return b""

    def _get_activate(self, frame: codec.Frame) -> bytes:
        return codec.reply(codec.CMD_GET_ACTIVATE, bytes((self.onoff,)), self.device_id)

    def _set_inputs(self, frame: codec.Frame) -> bytes:
        r1, r2 = codec.parse_int16_request(frame, 2)
        if self.use_limits and self.control_mode == 0:
            lo, hi = self.q_limits
            r1, r2 = max(lo, min(hi, r1)), max(lo, min(hi, r2))  # as _clamp
        self.refs = [r1, r2]
        if self.onoff & STATE_ON:
            self.physics.set_reference(r1, self.clock.now())
        return b""

    def _get_inputs(self, frame: codec.Frame) -> bytes:
        return codec.reply_int16(codec.CMD_GET_INPUTS, tuple(self.refs), self.device_id)

    def _get_measurements(self, frame: codec.Frame) -> bytes:
        q, _ = self._measure()
        return codec.reply_int16(codec.CMD_GET_MEASUREMENTS, (q, 0, 0), self.device_id)

    def _get_currents(self, frame: codec.Frame) -> bytes:
        _, i = self._measure()
        return codec.reply_int16(codec.CMD_GET_CURRENTS, (i, 0), self.device_id)

    def _get_curr_and_meas(self, frame: codec.Frame) -> bytes:
        q, i = self._measure()
        return codec.reply_int16(codec.CMD_GET_CURR_AND_MEAS, (i, 0, q, 0, 0), self.device_id)

    def _hand_calibrate(self, frame: codec.Frame) -> bytes:
        speed, reps = codec.parse_int16_request(frame, 2)
        if (speed, reps) == (-1, -1):
            return b""
        return self._ok(frame)

    def _param_list(self, frame: codec.Frame) -> bytes:
        if len(frame.payload) < 2:
            raise FrameError("param list needs an index")
        index = struct.unpack(">H", frame.payload[:2])[0]
        if index == 0:
            return self.param_list_packet()
        self._set_param(index, frame.payload[2:])
        if self.firmware == 6 and self.acks == "firmware":
            return b""  # the 6.x firmware applies a write and says nothing
        return self._ok(frame)

    def _set_param(self, index: int, raw: bytes) -> None:
        try:
            if index == codec.PARAM_POS_LIMITS:
                lo, hi = struct.unpack(">2i", raw[:8])
                self.q_limits = (lo, hi)
            elif index == codec.PARAM_RESOLUTIONS:
                self.res = tuple(raw[:3])  # type: ignore[assignment]
            elif index == codec.PARAM_POS_LIMIT_ENABLE:
                self.use_limits = bool(raw[0])
            elif index == codec.PARAM_ID:
                self.device_id = raw[0]
            elif index == codec.PARAM_CURRENT_LIMIT:
                self.current_limit_ma = struct.unpack(">h", raw[:2])[0]
            elif index == codec.PARAM_CONTROL_MODE:
                self.control_mode = raw[0]
        except (struct.error, IndexError) as exc:
            raise FrameError(f"parameter {index}: short value") from exc

    def param_list_packet(self) -> bytes:
        """The long packet the legacy firmware sends for the whole list (LEN wrapped)."""
        slot = codec.encode_param_slot
        slots = [
            slot(2, (self.device_id,), "1 - ID:"),
            slot(7, (0.04, 0.0, 0.06), "2 - Pos. PID [P, I, D]:"),
            slot(7, (0.0, 0.0, 0.0), "3 - Curr. PID [P, I, D]:"),
            slot(0, (0,), "4 - Startup activation:"),
            slot(0, (0,), "5 - Input mode:"),
            slot(0, (self.control_mode,), "6 - Control mode:"),
            slot(2, self.res, "7 - Resolutions:"),
            slot(3, (0, 0, 0), "8 - Measurement Offsets:"),
            slot(7, (1.0, 1.0, 1.0), "9 - Multipliers:"),
            slot(0, (int(self.use_limits),), "10 - Pos. limit active:"),
            slot(5, self.q_limits, "11 - Pos. limits [inf, sup]:"),
            slot(5, (0, 0), "12 - Max steps [neg, pos]:"),
            slot(3, (self.current_limit_ma,), "13 - Current limit:"),
        ]
        menus = [b"0 -> USB\r\n1 -> Handle\r\n", b"0 -> Position\r\n1 -> PWM\r\n"]
        return codec.encode_param_list(slots, menus, self.device_id)

    def _usage_text(self) -> bytes:
        """GET_INFO type 1, laid out as the firmware's usage statistics; it counts what it
        reported to the host, where the firmware counts every control cycle."""
        step_q, step_i = max(1, self.q_limits[1] // 10), max(1, self.current_limit_ma // 4)
        lines = ["", "USAGE STATISTICS", "", "Positions histogram (ticks):"]
        lines += [f"Bin {k} [{step_q * (k - 1) + 1}-{step_q * k}]: {n}"
                  for k, n in enumerate(self.position_hist, 1)]
        lines += ["", "Current histogram (mA):"]
        lines += [f"Threshold {k} [{step_i * (k - 1)}-{step_i * k}]: {n}"
                  for k, n in enumerate(self.current_hist, 1)]
        return "\r\n".join([*lines, "", ""]).encode("ascii")

    def _info_text(self) -> bytes:
        q, i = self.physics.measure(self.clock.now())
        lines = [
            "",
            f"Firmware version: {FIRMWARE_NAME} {FIRMWARE_VERSIONS[self.firmware]}",
            "",
            "DEVICE INFO",
            f"ID: {self.device_id}",
            "",
            "MOTOR 1 INFO",
            f"Motor reference - Position: {self.refs[0]}",
            f"Motor enabled: {'YES' if self.active else 'NO'}",
            "",
            "MEASUREMENTS INFO",
            f"Sensor value: {q}, 0, 0",
            f"Current: {i}",
            "",
        ]
        return "\r\n".join(lines).encode("ascii")

    def _get_info(self, frame: codec.Frame) -> bytes:
        if len(frame.payload) != 2:
            raise FrameError("get info takes a two-byte type")
        kind = struct.unpack(">H", frame.payload)[0]
        if kind == codec.INFO_ALL:
            text = self._info_text()
        elif kind == codec.INFO_USAGE:
            text = self._usage_text()
        elif kind in _SD_INFO_TYPES:
            return self._refuse(f"GET_INFO type {kind}", "reads a SoftHand PRO's SD card, and "
                                "the emulated hand has none")
        else:
            return self._refuse(f"GET_INFO type {kind}", "not an info type; the firmware "
                                "ignores it")
        if self.firmware == 7:
            return _firmware7.info_frame(text, self.device_id)
        return text  # legacy: raw ASCII, no framing


# ------------------------------------------------------------------------------- on a pty


def serve_fd(fd: int, emulator: QbDeviceEmulator, stop: threading.Event,
             link: PtyLink | None = None, relay: PtyRelay | None = None) -> None:
    """Answer requests arriving on ``fd`` (a pty master) until ``stop`` is set; with ``link``,
    let each new client in after the last one closed (see :mod:`hardware.pty_link`); with
    ``relay``, also answer on the doors behind ``--link`` (see :mod:`hardware.pty_relay`)."""
    watch = link.watch if link is not None else None
    while not stop.is_set():
        masters = [fd, *(relay.masters() if relay is not None else ())]
        watches = [w for w in (watch, relay.watch if relay is not None else None)
                   if w is not None]
        ready, _, _ = select.select(masters + watches, [], [], 0.05)
        if watch is not None and watch in ready:
            link.update()  # type: ignore[union-attr]
        if relay is not None and relay.watch in ready and relay.update():
            continue  # a door opened or went: the descriptors above may be stale
        for master in masters:
            if master in ready:
                _answer(master, emulator, stop)


def _answer(fd: int, emulator: QbDeviceEmulator, stop: threading.Event) -> None:
    try:
        data = os.read(fd, 4096)
    except OSError:  # EIO: nobody has the other side open right now
        stop.wait(0.01)
        return
    out = emulator.feed(data) if data else b""
    try:
        while out:
            out = out[os.write(fd, out):]
    except OSError:  # the client went away mid-reply
        pass


def serve_pty(emulator: QbDeviceEmulator, wiretap: str | None = None, *,
              link: str | None = None, mode: int | None = None) -> int:
    """Serve ``emulator`` (e.g. ``hardware.sim.standalone.standalone_hand()``) on a new
    pseudo-terminal until SIGINT/SIGTERM.

    The first line printed is the device path for the driver to open; any number of clients
    may open it one after another (``TIOCEXCL`` included, see ``hardware.pty_link``).
    ``wiretap`` names a file that gets one ``<monotonic_ns> <hex>`` line per frame received
    (see ``wiretap``). ``link`` is a symlink that gives each client a fresh pty
    (:mod:`hardware.pty_relay`; removed at exit), ``mode`` the ptys' permission bits
    (ValueError, saying why, if the link cannot be made). What the emulated hand does not carry
    out goes to standard error, with the totals at exit.
    """
    device_id, (q_min, q_max), firmware = emulator.device_id, emulator.q_limits, emulator.firmware
    if emulator.log is None:
        emulator.log = _say
    pty = PtyLink(mode=mode)
    try:
        relay = (PtyRelay(link, mode, held_elsewhere=pty.held_exclusively, log=_say)
                 if link is not None else None)
    except BaseException:
        pty.close()
        raise
    if wiretap:
        emulator.tap = WireTap(wiretap)
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    print(pty.path, flush=True)
    sn = f", S/N {emulator.serial_number:010d}" if firmware == 7 else ""
    acks = "; ACKs as qbAPI v6.1.0 expects them" if emulator.acks == "qbapi" else ""
    _say(f"{emulator.kind}, id {device_id}, limits [{q_min}, {q_max}], firmware "
         f"{FIRMWARE_VERSIONS[firmware]}{sn}{acks}; Ctrl-C stops")
    if relay is not None:
        _say(f"{relay.link} -> a fresh pty for each client (now {relay.spare.path})")
    try:
        serve_fd(pty.master, emulator, stop, pty, relay)
    finally:
        if relay is not None:
            relay.close()
        pty.close()
        if emulator.tap is not None:
            emulator.tap.close()
        if emulator.stats.refused:
            _say(f"not carried out: {emulator.stats.summary()}")
    return 0


def _say(line: str) -> None:
    print(f"qb SoftHand emulator: {line}", file=sys.stderr, flush=True)
