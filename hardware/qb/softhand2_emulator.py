"""A SoftHand 2 Motors answering byte for byte (docs/protocol-qb.md, "SoftHand 2 Motors").

The same device as :class:`hardware.qb.emulator.QbDeviceEmulator` (framing, firmware 6.x or
7.x replies, parameter list, info text), with what the two-motor hand does differently:

* SET_INPUTS sets both motors' references, each clamped into ``[inf, sup]``;
* GET_MEASUREMENTS answers four encoders (both encoders of a motor read its position),
  GET_CURRENTS a current per motor, GET_CURR_AND_MEAS the two currents then the four encoders;
* parameter 11 holds four values, ``[inf, sup]`` for each motor, the lower one negative;
* SET_SYNERGIES (148) sets the additive synergies, motor references ``(a + b, a - b)``, and
  GET_SYNERGIES (149) reads them back from the encoders, ``((p1 + p2) / 2, (p1 - p2) / 2)``:
  what a host's homing waits on.

Its physics is a ``TwoMotorPhysics``, in a dry run ``hardware.sim.two_motors.TwoMotorHand``
(``hardware.sim.two_motors.softhand2_for`` builds both). By default it answers as the
7.x firmware with the serial number 0060200001, so the host can tell it is a SoftHand 2.
"""

from __future__ import annotations

import struct
from typing import Protocol

from hardware.base import DEVICE_Q_MAX, Clock, FrameError, HandPhysics
from hardware.qb import codec
from hardware.qb import softhand2_codec as sh2
from hardware.qb.emulator import FIRMWARE_VERSIONS, QbDeviceEmulator

SERIAL_SOFTHAND2 = 60200001  # 0060200001: type 006, sub-type 020
# The emulated hand's position limits: its motors wind 3000 ticks past open (homing drives
# them there) and the closure span L + l is the one-motor hand's full closure.
INF, SUP = -3000, DEVICE_Q_MAX + 3000
STATE_BOTH = 0x03  # bits 0 and 1: motor 1 and motor 2


class TwoMotorPhysics(HandPhysics, Protocol):
    """What the SoftHand 2 emulator drives (``hardware.sim.two_motors.TwoMotorHand``): two
    motors between the limits ``[inf, sup]``, and, as ``HandPhysics``, their one closure."""

    inf: int
    sup: int

    def set_references(self, r1: int, r2: int, t: float) -> None: ...
    def positions(self, t: float) -> tuple[int, int]: ...
    def currents(self, t: float) -> tuple[int, int]: ...
    def set_enabled(self, on: bool, t: float) -> None: ...


class SoftHand2Emulator(QbDeviceEmulator):
    """The device side of one SoftHand 2 Motors on one serial line."""

    kind = "SoftHand 2 Motors"

    def __init__(self, hand: TwoMotorPhysics, clock: Clock, device_id: int = 1, *,
                 firmware: int = 7, serial_number: int | None = None,
                 acks: str = "firmware", current_limit_ma: int = 750) -> None:
        if serial_number is None and firmware == 7:
            serial_number = SERIAL_SOFTHAND2
        super().__init__(hand, clock, device_id, (hand.inf, hand.sup), firmware=firmware,
                         serial_number=serial_number, acks=acks,
                         current_limit_ma=current_limit_ma)
        self.hand = hand
        self._handlers.update({
            codec.CMD_GET_MEASUREMENTS: self._get_measurements,
            codec.CMD_GET_CURRENTS: self._get_currents,
            codec.CMD_GET_CURR_AND_MEAS: self._get_curr_and_meas,
            sh2.CMD_SET_SYNERGIES: self._set_synergies,
            sh2.CMD_GET_SYNERGIES: self._get_synergies,
        })

    @property
    def both_active(self) -> bool:
        """Both motors on."""
        return self.onoff & STATE_BOTH == STATE_BOTH

    def _drive(self) -> None:
        if self.onoff & 0x01:
            self.hand.set_references(self.refs[0], self.refs[1], self.clock.now())

    def _clamp2(self, r1: int, r2: int) -> list[int]:
        return [self._clamp(r1), self._clamp(r2)]

    # -- commands ---------------------------------------------------------------------------

    def _activate(self, frame: codec.Frame) -> bytes:
        if len(frame.payload) != 1:
            raise FrameError("activate takes one byte")
        t = self.clock.now()
        was_on = self.active
        self.onoff = frame.payload[0]
        if self.active and not was_on:
            # as the firmware does: each motor's reference starts where the motor is
            self.refs = self._clamp2(*self.hand.positions(t))
            self.hand.set_enabled(True, t)
            self._drive()
        elif was_on and not self.active:
            self.hand.set_enabled(False, t)
        return b""

    def _set_inputs(self, frame: codec.Frame) -> bytes:
        self.refs = self._clamp2(*codec.parse_int16_request(frame, 2))
        self._drive()
        return b""

    def _set_synergies(self, frame: codec.Frame) -> bytes:
        a, b = codec.parse_int16_request(frame, 2)
        self.refs = self._clamp2(a + b, a - b)
        self._drive()
        return b""

    def _get_synergies(self, frame: codec.Frame) -> bytes:
        p1, p2 = self.hand.positions(self.clock.now())
        return codec.reply_int16(sh2.CMD_GET_SYNERGIES, (round((p1 + p2) / 2),
                                                         round((p1 - p2) / 2)), self.device_id)

    def _encoders(self) -> tuple[int, int, int, int]:
        t = self.clock.now()
        p1, p2 = self.hand.positions(t)
        self._count(p1 + p2, max(self.hand.currents(t), key=abs))
        return p1, p1, p2, p2

    def _get_measurements(self, frame: codec.Frame) -> bytes:
        return codec.reply_int16(codec.CMD_GET_MEASUREMENTS, self._encoders(), self.device_id)

    def _get_currents(self, frame: codec.Frame) -> bytes:
        return codec.reply_int16(codec.CMD_GET_CURRENTS, self.hand.currents(self.clock.now()),
                                 self.device_id)

    def _get_curr_and_meas(self, frame: codec.Frame) -> bytes:
        currents = self.hand.currents(self.clock.now())
        return codec.reply_int16(codec.CMD_GET_CURR_AND_MEAS, (*currents, *self._encoders()),
                                 self.device_id)

    def _init_mem(self, frame: codec.Frame) -> bytes:
        answer = super()._init_mem(frame)
        self.q_limits = (INF, SUP)
        return answer

    def _set_param(self, index: int, raw: bytes) -> None:
        if index != codec.PARAM_POS_LIMITS:
            super()._set_param(index, raw)
            return
        try:
            lo, hi, lo2, hi2 = struct.unpack(">4i", raw[:16])
        except struct.error as exc:
            raise FrameError("parameter 11 of a SoftHand 2 takes four int32 values") from exc
        if (lo, hi) == (lo2, hi2):  # the firmware keeps one pair for both motors
            self.q_limits = (lo, hi)

    def param_list_packet(self) -> bytes:
        """The long packet, with parameter 11 holding each motor's ``[inf, sup]``."""
        packet = super().param_list_packet()
        body = bytearray(packet[4:-1])
        at = 2 + codec.PARAM_SLOT_BYTES * (codec.PARAM_POS_LIMITS - 1)
        lo, hi = self.q_limits
        body[at : at + codec.PARAM_SLOT_BYTES] = codec.encode_param_slot(
            5, (lo, hi, lo, hi), "11 - Pos. limits [inf, sup]:")
        return packet[:4] + bytes(body) + bytes((codec.checksum(body),))

    def _info_text(self) -> bytes:
        t = self.clock.now()
        (p1, p2), (i1, i2) = self.hand.positions(t), self.hand.currents(t)
        on = "YES" if self.active else "NO"
        lines = [
            "", f"Firmware version: SoftHand2-emulator {self._version}", "",
            "DEVICE INFO", f"ID: {self.device_id}", "",
            "MOTOR 1 INFO", f"Motor reference - Position: {self.refs[0]}", f"Motor enabled: {on}",
            "", "MOTOR 2 INFO", f"Motor reference - Position: {self.refs[1]}",
            f"Motor enabled: {on}", "",
            "MEASUREMENTS INFO", f"Sensor value: {p1}, {p1}, {p2}, {p2}",
            f"Current: {i1}, {i2}", "",
        ]
        return "\r\n".join(lines).encode("ascii")

    @property
    def _version(self) -> str:
        return FIRMWARE_VERSIONS[self.firmware]
