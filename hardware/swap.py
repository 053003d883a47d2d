"""Telling swapped ports apart from a silent device: when the hand's port answers like the
sensor board (or the other way round), the operator swapped ``--hand`` and ``--sensors``.

Two clues, either enough: what the other device sends on its own (the board's banner and
sample lines; the hand's ping reply when pinged), and, for real USB ports, what the port says
it is (``hardware.ports``: a "QB Robotics" FTDI chip or an Arduino vendor id). Pure checks
plus one listing of the machine's ports; no port is opened here.
"""

from __future__ import annotations

import re

from hardware.base import DeviceError

_SENSOR_LINE = re.compile(rb"\$(B,fsr_board,|D,\d+,\d+,\d+,)")
_QB_PING_REPLY = re.compile(rb"::[\x00-\x7f](\x02\x00\x00|\x06\x00[\s\S]{5})", re.DOTALL)


# a SoftHand ping to the broadcast id (any hand answers), spelled out here so the sensor
# board's driver needs nothing of the hand's codec (docs/protocol-qb.md: `:: id LEN cmd chk`)
SOFTHAND_PING = bytes.fromhex("3A 3A 00 02 00 00")


class SwappedPortsError(DeviceError):
    """The port answers like the other device of the rig."""


def sounds_like_sensor_board(data: bytes) -> bool:
    """Bytes that hold the FSR board's banner or a sample line."""
    return _SENSOR_LINE.search(data) is not None


def sounds_like_softhand(data: bytes) -> bool:
    """Bytes that hold a SoftHand's ping reply (6.x empty, 7.x with the serial number)."""
    return _QB_PING_REPLY.search(data) is not None


def usb_kind(port: str) -> str | None:
    """``softhand`` or ``arduino`` when the USB identity of ``port`` says so with confidence."""
    try:
        from hardware.ports import scan

        for guess in scan():
            if guess.device == port and guess.likely:
                return guess.kind
    except Exception:  # noqa: BLE001 - a clue only: no listing, no clue
        return None
    return None
