"""Frames of the load-cell board (docs/devices.md, "The frame"): pure, standard library only.

Every frame is binary, little-endian (the AVR's byte order)::

    A5 5A | kind | payload | crc16 (2 bytes, little-endian)

``crc16`` is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF; ``binascii.crc_hqx(.., 0xFFFF)``)
of the kind byte and the payload. The kind fixes the payload's length:

=======  ===========================================================  =====  ==================
kind     payload                                                      bytes  when
=======  ===========================================================  =====  ==================
``D``    seq u16, t_us u32, force_mN i32                              15     each HX711 sample
``B``    ``LC``, firmware major/minor/patch u8, rate_hz u8, gain u8   12     at reset, on ``V``
``E``    code u8 (1: the HX711 stopped answering)                     6      once a second then
=======  ===========================================================  =====  ==================

``seq`` counts samples (it wraps at 65536, 13.6 min at 80 Hz); ``t_us`` is the board's
``micros()`` when the HX711 signalled the sample ready (it wraps after 71.6 min); ``force_mN``
is the force in millinewtons through the board's own scale (signed: a tared cell reads a
little below zero at rest). The host's only command is the line ``V\\n``: send the banner.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass
from typing import NamedTuple

SYNC = b"\xa5\x5a"
BOARD_ID = b"LC"
KIND_DATA, KIND_BANNER, KIND_ERROR = b"D"[0], b"B"[0], b"E"[0]
SEQ_MOD = 1 << 16
T_MOD = 1 << 32
FORCE_LIMIT_MN = 1 << 31
ERROR_NO_AMPLIFIER = 1
COMMAND_BANNER = b"V\n"

_DATA = struct.Struct("<HIi")
_BANNER = struct.Struct("<2s5B")
_ERROR = struct.Struct("<B")
_CRC = struct.Struct("<H")
# frame length (sync + kind + payload + crc) by kind byte
LENGTHS = {KIND_DATA: 3 + _DATA.size + 2, KIND_BANNER: 3 + _BANNER.size + 2,
           KIND_ERROR: 3 + _ERROR.size + 2}


class FrameError(ValueError):
    """Bytes that are not one valid frame (wrong sync, kind, length, checksum, range)."""


class Sample(NamedTuple):
    """One HX711 sample: sequence number, board time (us, 32-bit), force (mN)."""

    seq: int
    t_us: int
    force_mn: int


@dataclass(frozen=True, slots=True)
class Banner:
    """The board's greeting: firmware version, the HX711's sample rate and its gain."""

    version: str
    rate_hz: int
    gain: int


@dataclass(frozen=True, slots=True)
class BoardFault:
    """The board says something is wrong with the amplifier (``code``)."""

    code: int


Frame = Sample | Banner | BoardFault


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (the sketch's ``_crc_xmodem_update`` loop from 0xFFFF)."""
    return binascii.crc_hqx(data, 0xFFFF)


def _frame(body: bytes) -> bytes:
    return SYNC + body + _CRC.pack(crc16(body))


def encode_sample(seq: int, t_us: int, force_mn: int) -> bytes:
    """The 15 bytes of one sample frame, as the sketch sends them."""
    if not 0 <= seq < SEQ_MOD or not 0 <= t_us < T_MOD:
        raise FrameError(f"seq {seq} or t_us {t_us} out of range")
    if not -FORCE_LIMIT_MN <= force_mn < FORCE_LIMIT_MN:
        raise FrameError(f"force {force_mn} mN outside 32 bits")
    return _frame(bytes((KIND_DATA,)) + _DATA.pack(seq, t_us, force_mn))


def encode_banner(version: str, rate_hz: int, gain: int) -> bytes:
    """The banner the board sends at reset and on ``V``."""
    try:
        major, minor, patch = (int(p) for p in version.split("."))
        body = bytes((KIND_BANNER,)) + _BANNER.pack(BOARD_ID, major, minor, patch, rate_hz, gain)
    except (ValueError, struct.error) as exc:
        raise FrameError(f"banner {version!r}, {rate_hz} Hz, gain {gain}: {exc}") from None
    return _frame(body)


def encode_fault(code: int) -> bytes:
    """A fault frame (``ERROR_NO_AMPLIFIER``: the HX711 stopped signalling samples)."""
    if not 0 <= code < 256:
        raise FrameError(f"fault code {code} outside a byte")
    return _frame(bytes((KIND_ERROR,)) + _ERROR.pack(code))


def encode(frame: Frame) -> bytes:
    """The bytes of any frame (the inverse of ``decode``)."""
    if isinstance(frame, Sample):
        return encode_sample(*frame)
    if isinstance(frame, Banner):
        return encode_banner(frame.version, frame.rate_hz, frame.gain)
    return encode_fault(frame.code)


def decode(data: bytes) -> Frame:
    """Exactly one frame's bytes -> the frame; ``FrameError`` for anything else."""
    if data[:2] != SYNC or len(data) < 3:
        raise FrameError(f"no sync bytes at the start of {data[:16]!r}")
    kind = data[2]
    length = LENGTHS.get(kind)
    if length is None:
        raise FrameError(f"unknown frame kind 0x{kind:02X}")
    if len(data) != length:
        raise FrameError(f"a {chr(kind)} frame is {length} bytes, not {len(data)}")
    body = data[2:-2]
    (crc,) = _CRC.unpack_from(data, length - 2)
    if crc != crc16(body):
        raise FrameError(f"checksum mismatch in {data.hex(' ')}")
    if kind == KIND_DATA:
        return Sample(*_DATA.unpack_from(body, 1))
    if kind == KIND_ERROR:
        return BoardFault(body[1])
    board, major, minor, patch, rate, gain = _BANNER.unpack_from(body, 1)
    if board != BOARD_ID:
        raise FrameError(f"a banner from board {board!r}, not a load-cell board")
    return Banner(f"{major}.{minor}.{patch}", rate, gain)


class FrameDecoder:
    """Incremental decoder: feed it bytes as they arrive, get the valid frames back.

    Bytes before a sync pair, a frame of unknown kind and a frame whose checksum fails are
    dropped and counted in ``corrupt`` (one count per stretch between good frames); the search
    for the next frame restarts one byte after the bad sync pair, so a frame glued to garbage
    or to a torn frame is still found. Never raises.
    """

    __slots__ = ("_buf", "_dropping", "corrupt")

    def __init__(self) -> None:
        self._buf = b""
        self._dropping = False  # inside a dropped stretch: it is counted once
        self.corrupt = 0

    def reset(self) -> None:
        """Forget a partial frame (the board reset)."""
        self._buf = b""
        self._dropping = False

    def _drop(self) -> None:
        if not self._dropping:
            self.corrupt += 1
            self._dropping = True

    def feed(self, data: bytes) -> list[Frame]:
        """Decode every complete frame in what was left plus ``data``."""
        buf = self._buf + data if self._buf else data
        frames: list[Frame] = []
        start, n = 0, len(buf)
        while True:
            sync = buf.find(SYNC, start)
            if sync < 0:
                # keep a trailing A5: it may be the first half of the next sync pair
                keep = n - 1 if n > start and buf[-1] == SYNC[0] else n
                if keep > start:
                    self._drop()
                start = keep
                break
            if sync > start:
                self._drop()  # noise (or a torn frame) before this sync pair
            if sync + 3 > n:
                start = sync
                break
            length = LENGTHS.get(buf[sync + 2])
            if length is not None and sync + length > n:
                start = sync
                break
            try:
                if length is None:
                    raise FrameError("unknown kind")
                frames.append(decode(buf[sync:sync + length]))
            except FrameError:
                self._drop()
                start = sync + 1
                continue
            self._dropping = False
            start = sync + length
        self._buf = buf[start:]
        return frames
