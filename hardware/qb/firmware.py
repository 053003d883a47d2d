"""What differs on the wire between the SoftHand's legacy (6.x) firmware and the newer 7.x
firmware, and what a 7.x serial number says the device is (docs/design.md, "SoftHand
firmware"). Pure codecs: no I/O.

Both firmwares take the same legacy command set; 7.x changes only some replies:

* PING carries the device's serial number (4 bytes, big-endian) where 6.x sends nothing;
* GET_INFO is a frame whose LEN byte counts 32-byte units (``4 + LEN * 32`` bytes in all);
* ACKs echo the command and carry the result in one data byte, and a parameter write
  (GET_PARAM_LIST with an index) is ACKed, where 6.x says nothing.

The serial number, printed as 10 zero-padded decimal digits, starts with the device type
(3 digits) and sub-type (3 digits): 006/001 is a one-motor SoftHand, 006/020 the two-motor
SoftHand 2, 006/100 a SoftClaw, 001 a qbmove.
"""

from __future__ import annotations

from dataclasses import dataclass

from hardware.base import FrameError
from hardware.qb import codec

INFO_UNIT = 32  # 7.x GET_INFO: LEN counts units of this many bytes
SOFTHAND = ("006", "001")
SOFTHAND_2 = ("006", "020")
_NAMES = {SOFTHAND: "SoftHand", SOFTHAND_2: "SoftHand 2 (two motors)",
          ("006", "100"): "SoftClaw"}
DEFAULT_SERIAL_7 = 60010001  # 0060010001: a SoftHand
SERIAL_LIMIT = 2**32  # the ping carries it in 4 bytes: 0 <= N < 2**32


def check_serial_number(number: int) -> int:
    """``number`` if it fits the ping's 4 bytes, else ValueError saying the range."""
    if not 0 <= number < SERIAL_LIMIT:
        raise ValueError(f"serial number {number} does not fit the ping's 4 bytes: "
                         f"give 0 .. {SERIAL_LIMIT - 1}")
    return number


@dataclass(frozen=True, slots=True)
class DeviceType:
    """What the ping said: the serial number (7.x) or nothing (6.x)."""

    serial_number: int | None

    @property
    def firmware(self) -> str:
        """``7.x`` when the ping carried a serial number, else ``6.x``."""
        return "6.x" if self.serial_number is None else "7.x"

    @property
    def digits(self) -> str | None:
        """The serial number as the 10 digits qbrobotics prints."""
        return None if self.serial_number is None else f"{self.serial_number:010d}"

    @property
    def code(self) -> tuple[str, str] | None:
        """(type, sub-type), e.g. ``("006", "001")``; None for 6.x."""
        d = self.digits
        return None if d is None else (d[0:3], d[3:6])

    @property
    def name(self) -> str:
        """What the device is, as the operator would call it."""
        code = self.code
        if code is None:
            return "SoftHand (6.x firmware: no type in the ping)"
        if code[0] == "001":
            return "qbmove"
        return _NAMES.get(code, f"unknown device type {code[0]}/{code[1]}")

    @property
    def is_softhand2(self) -> bool:
        """The ping named the two-motor SoftHand 2 (006/020)."""
        return self.code == SOFTHAND_2

    def refusal(self) -> str | None:
        """Why this device must not be driven as a one-motor SoftHand, or None."""
        code = self.code
        if code is None or code == SOFTHAND:
            return None
        if code == SOFTHAND_2:
            return (f"SoftHand 2 (two motors) is not supported yet by the one-motor driver "
                    f"`softhand` (serial number {self.digits}, type 006/020): it needs two "
                    "references and reports four positions; drive it with the driver "
                    "`softhand2` (rig profile: devices: hand: driver: softhand2)")
        return (f"device type {code[0]}/{code[1]} ({self.name}, serial number {self.digits}) "
                "is not a one-motor SoftHand (006/001); check which device is on this port")


def device_type(ping: codec.Frame) -> DeviceType:
    """The device type from a ping reply of either firmware."""
    return DeviceType(codec.decode_ping(ping))


def ping_reply(serial_number: int, device_id: int = 1) -> bytes:
    """A 7.x ping reply carrying ``serial_number``."""
    return codec.reply(codec.CMD_PING, int(serial_number).to_bytes(4, "big"), device_id)


def ack(command: int, ok: bool = True, device_id: int = 1) -> bytes:
    """A 7.x ACK: the command echoed, one data byte (1 = ok, 0 = error)."""
    return codec.reply(command, bytes((1 if ok else 0,)), device_id)


def info_frame(text: bytes, device_id: int = 1) -> bytes:
    """A 7.x GET_INFO reply: command, the text, zero padding, checksum; LEN in 32-byte units."""
    body = bytes((codec.CMD_GET_INFO,)) + text
    units = -(-(len(body) + 1) // INFO_UNIT)
    if units > 255:
        raise ValueError(f"info text of {len(text)} bytes does not fit a 7.x frame")
    body = body.ljust(units * INFO_UNIT - 1, b"\x00")
    return codec.HEADER + bytes((device_id, units)) + body + bytes((codec.checksum(body),))


def info_text(packet: bytes) -> str:
    """The info text of either firmware's GET_INFO reply (6.x: raw ASCII; 7.x: framed)."""
    if packet[:2] != codec.HEADER:
        return packet.decode("ascii", "replace")
    if len(packet) < 4:
        raise FrameError(f"info frame: {len(packet)} bytes")
    size = packet[3] * INFO_UNIT
    body = packet[4 : 4 + size]
    if len(body) != size or size < 2:
        raise FrameError(f"info frame: LEN {packet[3]} wants {size} bytes, got {len(body)}")
    if body[0] != codec.CMD_GET_INFO:
        raise FrameError(f"info frame: command byte {body[0]}")
    if codec.checksum(body[:-1]) != body[-1]:
        raise FrameError("info frame: bad checksum")
    return body[1:-1].rstrip(b"\x00").decode("ascii", "replace")
