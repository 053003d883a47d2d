"""Frames of the sensor board (firmware/README.md): pure, standard library only.

Every frame is one ASCII line ``$<body>*<crc>\\n``; ``crc`` is CRC-16/CCITT-FALSE (poly 0x1021,
init 0xFFFF; ``binascii.crc_hqx(body, 0xFFFF)``) of the body bytes, as four upper-case hex
digits. The body is a kind letter and comma-separated fields:

==========  ================================================  =========================
kind        fields                                            when
==========  ================================================  =========================
``D``       seq, t_us, a0, a1, a2 [, a3]                      each sample
``B``       ``fsr_board``, version, rate_hz, channels         at reset and on ``V``
``T``       t_us                                              a time beacon (``K<hz>``)
``P``       t_us, seq                                         reply to ``P``
``R``       rate_hz                                           reply to ``R<hz>``
``S``       0 or 1                                            reply to ``S0`` / ``S1``
``C``       channels (3 or 4)                                 reply to ``C3`` / ``C4``
``K``       beacon rate limit in Hz (0: off)                  reply to ``K<hz>``
``E``       what was refused (``rate``, ``command``, ...)     a refused command
==========  ================================================  =========================

``seq`` and ``t_us`` are the board's unsigned 32-bit counters (``t_us`` is ``micros()``, which
wraps after 71.6 min); readings are 10-bit counts. Host commands are plain lines
(``R100\\n``, ``S1\\n``, ``C4\\n``, ``P\\n``, ``V\\n``) without a checksum: the board answers
every accepted one, so the host sees whether it arrived. A beacon carries only the board's
time, stamped as it goes out on an idle line: between samples it gives the host's clock fit
more frames that nothing held back (docs/model.md, "One clock").
"""

from __future__ import annotations

import binascii
import re
from dataclasses import dataclass
from typing import NamedTuple

from hardware.base import FrameError

U32 = 1 << 32
ADC_MAX = 1023
MAX_LINE = 96  # longest valid frame is ~56 bytes; a longer line without '\n' is garbage
BOARD_NAME = "fsr_board"
_HEX = frozenset(b"0123456789ABCDEF")
_REPLY_KINDS = frozenset("PRSCKE")
_REPLY_FIELDS = {"P": 2, "R": 1, "S": 1, "C": 1, "K": 1, "E": 1}
MAX_BEACON_HZ = 1000  # as the firmware: K0..K1000
# a sample line that is well formed; its checksum and ranges are still to be checked. Bytes
# patterns: \d is ASCII digits only, as bytes.isdigit. Anything else takes the general path.
_DATA_LINE = re.compile(
    rb"\$(D,(\d+),(\d+),(\d+),(\d+),(\d+)(?:,(\d+))?)\*([0-9A-F]{4})\r?\n?"
)


class DataFrame(NamedTuple):
    """One sample: board sequence number, board time (us, 32-bit), ADC counts per channel.

    A NamedTuple rather than a frozen dataclass: one is made per sample, and building a
    frozen dataclass costs a setattr per field."""

    seq: int
    t_us: int
    raw: tuple[int, ...]


class Beacon(NamedTuple):
    """A time beacon: the board's ``micros()`` as the frame went out on an idle line."""

    t_us: int


@dataclass(frozen=True, slots=True)
class Banner:
    """The board's greeting at reset: firmware version, sample rate, channel count."""

    version: str
    rate_hz: int
    channels: int


@dataclass(frozen=True, slots=True)
class Reply:
    """An answer to a command: ``kind`` is the command letter (or ``E``), ``fields`` its values."""

    kind: str
    fields: tuple[str, ...]


Frame = DataFrame | Beacon | Banner | Reply


def crc16(body: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``body`` (what the firmware's ``_crc_xmodem_update`` from 0xFFFF
    computes)."""
    return binascii.crc_hqx(body, 0xFFFF)


def _frame(body: bytes) -> bytes:
    return b"$%s*%04X\n" % (body, binascii.crc_hqx(body, 0xFFFF))


def encode_data(seq: int, t_us: int, raw: tuple[int, ...] | list[int]) -> bytes:
    """The bytes of one sample frame, as the firmware sends them."""
    if not 0 <= seq < U32 or not 0 <= t_us < U32:
        raise FrameError(f"seq {seq} or t_us {t_us} outside 32 bits")
    n = len(raw)
    if (n != 3 and n != 4) or min(raw) < 0 or max(raw) > ADC_MAX:
        raise FrameError(f"readings {raw!r}: need 3 or 4 counts in 0..{ADC_MAX}")
    body = (b"D,%d,%d,%d,%d,%d" if n == 3 else b"D,%d,%d,%d,%d,%d,%d") % (seq, t_us, *raw)
    return b"$%s*%04X\n" % (body, binascii.crc_hqx(body, 0xFFFF))


def data_frame_size(frame: DataFrame) -> int:
    """How many bytes ``frame`` takes on the wire (``$D,<fields>*CRC\n``): a frame with more
    digits takes longer to send, and the host only sees it once its last byte is in."""
    fields = (frame.seq, frame.t_us, *frame.raw)
    return 8 + len(fields) + sum(len(str(v)) for v in fields)


def encode_beacon(t_us: int) -> bytes:
    """The bytes of one time beacon, as the firmware sends them."""
    if not 0 <= t_us < U32:
        raise FrameError(f"t_us {t_us} outside 32 bits")
    return _frame(b"T,%d" % t_us)


def beacon_size(beacon: Beacon) -> int:
    """How many bytes ``beacon`` takes on the wire (``$T,<t_us>*CRC\n``)."""
    return 9 + len(str(beacon.t_us))


def encode_banner(version: str, rate_hz: int, channels: int) -> bytes:
    """The reset banner."""
    return _frame(b"B,%s,%s,%d,%d" % (BOARD_NAME.encode(), version.encode("ascii"), rate_hz,
                                      channels))


def encode_reply(kind: str, *fields: object) -> bytes:
    """A command reply such as ``$R,100*....``."""
    if kind not in _REPLY_KINDS:
        raise FrameError(f"unknown reply kind {kind!r}")
    return _frame(",".join([kind, *(str(f) for f in fields)]).encode("ascii"))


def encode_command(letter: str, value: int | None = None) -> bytes:
    """A host command line: ``R100\\n``, ``S1\\n``, ``C4\\n``, ``K500\\n``, ``P\\n``, ``V\\n``."""
    if letter not in ("R", "S", "C", "K", "P", "V"):
        raise FrameError(f"unknown command {letter!r}")
    return f"{letter}{'' if value is None else int(value)}\n".encode("ascii")


def encode(frame: Frame) -> bytes:
    """The bytes of any frame (the inverse of ``decode_line``)."""
    if isinstance(frame, DataFrame):
        return encode_data(frame.seq, frame.t_us, frame.raw)
    if isinstance(frame, Beacon):
        return encode_beacon(frame.t_us)
    if isinstance(frame, Banner):
        return encode_banner(frame.version, frame.rate_hz, frame.channels)
    return encode_reply(frame.kind, *frame.fields)


def _uint(field: bytes, limit: int) -> int:
    if not field.isdigit() or len(field) > 10:  # bytes.isdigit: ASCII digits only, no sign
        raise FrameError(f"not an unsigned number: {field!r}")
    value = int(field)
    if value >= limit:
        raise FrameError(f"{value} out of range")
    return value


def decode_line(line: bytes) -> Frame:
    """Decode one line (``\\n`` optional); raise FrameError unless it is a valid frame."""
    m = _DATA_LINE.fullmatch(line)
    if m is not None and m.end(8) <= MAX_LINE:  # the sample, 100 a second: fewer steps
        body, seq, t_us, a0, a1, a2, a3, crc_hex = m.groups()
        if int(crc_hex, 16) != binascii.crc_hqx(body, 0xFFFF):
            raise FrameError(f"checksum mismatch in {line[: m.end(8)]!r}")
        seq, t_us = int(seq), int(t_us)
        if a3 is None:
            raw: tuple[int, ...] = (int(a0), int(a1), int(a2))
        else:
            raw = (int(a0), int(a1), int(a2), int(a3))
        if seq >= U32 or t_us >= U32 or max(raw) > ADC_MAX:
            raise FrameError(f"value out of range in {body!r}")
        return DataFrame(seq, t_us, raw)
    return _decode_general(line)


def _decode_general(line: bytes) -> Frame:
    """decode_line without the fast path for sample lines (every kind, every check)."""
    if line.endswith(b"\n"):
        line = line[:-1]
    if line.endswith(b"\r"):
        line = line[:-1]
    if not 8 <= len(line) <= MAX_LINE or line[0] != 0x24 or line[-5] != 0x2A:  # '$'...'*XXXX'
        raise FrameError(f"not a frame: {line[:MAX_LINE]!r}")
    body, crc_hex = line[1:-5], line[-4:]
    if not _HEX.issuperset(crc_hex):
        raise FrameError(f"bad checksum digits {crc_hex!r}")
    if int(crc_hex, 16) != binascii.crc_hqx(body, 0xFFFF):
        raise FrameError(f"checksum mismatch in {line!r}")
    fields = body.split(b",")
    kind = fields[0]
    if kind == b"D":
        numbers = fields[1:]
        if len(numbers) not in (5, 6):
            raise FrameError(f"sample with {len(numbers) - 2} readings")
        # bytes.isdigit is ASCII-only and rejects signs, spaces and '_' that int() would take
        if b"" in numbers or not b"".join(numbers).isdigit():
            raise FrameError(f"not unsigned numbers: {body!r}")
        seq, t_us, *raw = map(int, numbers)
        if seq >= U32 or t_us >= U32 or max(raw) > ADC_MAX:
            raise FrameError(f"value out of range in {body!r}")
        return DataFrame(seq, t_us, tuple(raw))
    if kind == b"B":
        if len(fields) != 5 or fields[1] != BOARD_NAME.encode():
            raise FrameError(f"bad banner {body!r}")
        channels = _uint(fields[4], 5)
        if channels not in (3, 4):
            raise FrameError(f"banner with {channels} channels")
        return Banner(fields[2].decode("ascii", "replace"), _uint(fields[3], 100_000), channels)
    if kind == b"T":
        if len(fields) != 2:
            raise FrameError(f"bad beacon {body!r}")
        return Beacon(_uint(fields[1], U32))
    name = kind.decode("ascii", "replace")
    if name not in _REPLY_KINDS or len(fields) - 1 != _REPLY_FIELDS[name]:
        raise FrameError(f"unknown frame {body!r}")
    if name != "E":
        for f in fields[1:]:
            _uint(f, U32)
    return Reply(name, tuple(f.decode("ascii", "replace") for f in fields[1:]))


class FrameDecoder:
    """Incremental decoder: feed it bytes as they arrive, get the valid frames back.

    A line that is not a valid frame is dropped and counted in ``corrupt``; decoding restarts
    at the last ``$`` of a line, so a frame glued to garbage (or to a truncated frame) is still
    found. Never raises.
    """

    __slots__ = ("_buf", "corrupt")

    def __init__(self) -> None:
        self._buf = b""
        self.corrupt = 0

    def reset(self) -> None:
        """Forget any partial line (e.g. after the board reset)."""
        self._buf = b""

    def feed(self, data: bytes) -> list[Frame]:
        """Decode every complete line in ``data`` (plus what was left from the last call)."""
        if not self._buf and data.find(b"\n") == len(data) - 1 and data[:1] == b"$":
            # the usual read: exactly one whole line, starting at its '$'
            line = data[:-1]
            if line.rfind(b"$") == 0:
                try:
                    return [decode_line(line)]
                except FrameError:
                    self.corrupt += 1
                    return []
        buf = self._buf + data if self._buf else data
        frames: list[Frame] = []
        start = 0
        while True:
            end = buf.find(b"\n", start)
            if end < 0:
                break
            line = buf[start:end]
            start = end + 1
            if not line or line == b"\r":
                continue
            dollar = line.rfind(b"$")
            if dollar < 0:
                self.corrupt += 1
                continue
            try:
                frames.append(decode_line(line[dollar:]))
            except FrameError:
                self.corrupt += 1
                continue
            if dollar > 0:
                self.corrupt += 1  # a torn frame or noise glued in front of a good one
        rest = buf[start:]
        if len(rest) > MAX_LINE:  # no newline for too long: keep only a possible frame start
            self.corrupt += 1
            dollar = rest.rfind(b"$")
            rest = rest[dollar:] if dollar >= 0 and len(rest) - dollar <= MAX_LINE else b""
        self._buf = rest
        return frames
