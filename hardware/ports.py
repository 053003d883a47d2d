"""Which serial port is which: classify pyserial's ``list_ports`` entries.

A SoftHand sits behind an FTDI USB-UART (vendor 0x0403) whose manufacturer string is
"QB Robotics" (docs/protocol-qb.md §1). The sensor board is an Arduino Uno: vendor 0x2341
(Arduino LLC) or 0x2A03 (Arduino.org); clones use a CH340 (0x1A86) or an FTDI chip, which is
why a bare FTDI port without the QB manufacturer string is only a "maybe".
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from serial.tools import list_ports
from serial.tools.list_ports_common import ListPortInfo

VID_FTDI = 0x0403
VID_ARDUINO = (0x2341, 0x2A03)
VID_CH340 = 0x1A86
QB_MANUFACTURER = "qb robotics"

SOFTHAND = "softhand"
ARDUINO = "arduino"
UNKNOWN = "unknown"


@dataclass(frozen=True, slots=True)
class PortGuess:
    """One port and what it probably is (``kind``), with the reason in words."""

    device: str
    kind: str
    likely: bool  # False: only a maybe (e.g. a bare FTDI chip)
    reason: str
    vid: int | None = None
    pid: int | None = None
    manufacturer: str | None = None
    product: str | None = None
    serial_number: str | None = None
    description: str | None = None

    def to_json(self) -> dict:
        """Plain data; ids as 4-digit hex strings as the USB world writes them."""
        d = asdict(self)
        d["vid"] = None if self.vid is None else f"{self.vid:04x}"
        d["pid"] = None if self.pid is None else f"{self.pid:04x}"
        return d


def classify(port: ListPortInfo) -> PortGuess:
    """Guess whether ``port`` is a SoftHand, an Arduino, or neither."""
    vid = port.vid
    manufacturer = (port.manufacturer or "").strip()
    product = (port.product or "").strip()
    text = f"{manufacturer} {product} {port.description or ''}".lower()

    def guess(kind: str, likely: bool, reason: str) -> PortGuess:
        return PortGuess(
            port.device, kind, likely, reason, vid, port.pid,
            port.manufacturer, port.product, port.serial_number, port.description,
        )  # fmt: skip

    if QB_MANUFACTURER in " ".join(manufacturer.lower().split()):
        return guess(SOFTHAND, True, 'manufacturer "QB Robotics"')
    if vid == VID_FTDI:
        if "arduino" in text:
            return guess(ARDUINO, False, "FTDI chip naming an Arduino (FTDI clone or old board)")
        return guess(
            SOFTHAND, False, "FTDI chip (0403) as on a SoftHand; FTDI Arduino clones look alike"
        )
    if vid in VID_ARDUINO:
        return guess(ARDUINO, True, f"Arduino vendor id {vid:04x}")
    if vid == VID_CH340:
        return guess(ARDUINO, True, "CH340 USB-serial (1a86): an Arduino clone")
    if "arduino" in text:
        return guess(ARDUINO, True, "described as an Arduino")
    return guess(UNKNOWN, False, "no known vendor id" if vid is None else f"vendor {vid:04x}")


def scan() -> list[PortGuess]:
    """Every serial port on this machine, classified, in device order."""
    return [classify(p) for p in sorted(list_ports.comports(), key=lambda p: p.device)]
