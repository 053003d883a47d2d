"""The qbrobotics legacy (6.x) serial protocol as pure byte functions: no I/O, stdlib only.

Frame (both directions, docs/protocol-qb.md §2)::

    3A 3A  id  LEN  cmd  payload[LEN-2]  chk        chk = XOR(cmd, *payload)

Integers are big-endian; positions, currents and references are int16. The host side
encodes requests and decodes replies; the device side (used by the emulator) parses
requests and encodes replies. Bad bytes raise only :class:`hardware.base.FrameError`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from functools import reduce
from operator import xor
from typing import NamedTuple

from hardware.base import FrameError

HEADER = b"::"
MIN_LEN = 2  # LEN <= 1 is dropped by the firmware
MAX_LEN = 128  # LEN > 128 is dropped by the firmware
INFO_ALL, INFO_USAGE = 0, 1  # GET_INFO types: the full text, the usage statistics
INFO_QUERY = b"?\r\n"  # raw 3-byte string that makes the device print its info text
BROADCAST_ID = 0

# Command codes (qbAPI/FW/API7 commands.h)
CMD_PING = 0
CMD_SET_ZEROS = 1
CMD_STORE_PARAMS = 3
CMD_STORE_DEFAULT_PARAMS = 4
CMD_RESTORE_PARAMS = 5
CMD_GET_INFO = 6
CMD_BOOTLOADER = 9
CMD_INIT_MEM = 10
CMD_CALIBRATE = 11  # qbmove stiffness calibration: not a SoftHand command
CMD_GET_PARAM_LIST = 12
CMD_HAND_CALIBRATE = 13
CMD_ACTIVATE = 128
CMD_GET_ACTIVATE = 129
CMD_SET_INPUTS = 130
CMD_GET_INPUTS = 131
CMD_GET_MEASUREMENTS = 132
CMD_GET_CURRENTS = 133
CMD_GET_CURR_AND_MEAS = 134
CMD_GET_EMG = 136
CMD_GET_VELOCITIES = 137
CMD_GET_COUNTERS = 138  # qbmove counters: not a SoftHand command
CMD_GET_ACCEL = 139
CMD_SET_BAUDRATE = 144
CMD_GET_JOYSTICK = 146
CMD_SET_INPUTS_ACK = 147

ACK_OK = 1
ACK_ERROR = 0

# Parameter ids fixed across firmwares (docs/protocol-qb.md §4); ids >= 14 differ: find by label.
PARAM_ID = 1
PARAM_POS_PID = 2
PARAM_CURR_PID = 3
PARAM_STARTUP_ACTIVATION = 4
PARAM_INPUT_MODE = 5
PARAM_CONTROL_MODE = 6
PARAM_RESOLUTIONS = 7
PARAM_OFFSETS = 8
PARAM_MULTIPLIERS = 9
PARAM_POS_LIMIT_ENABLE = 10
PARAM_POS_LIMITS = 11
PARAM_MAX_STEPS = 12
PARAM_CURRENT_LIMIT = 13

PARAM_SLOT_BYTES = 50
MENU_BYTES = 150

# type code -> (struct format of one value, size); 9 = string, one byte per character
PARAM_TYPES: dict[int, tuple[str, int]] = {
    0: ("B", 1),  # flag
    1: ("b", 1),
    2: ("B", 1),
    3: ("h", 2),
    4: ("H", 2),
    5: ("i", 4),
    6: ("I", 4),
    7: ("f", 4),
    8: ("d", 8),
    9: ("s", 1),
}

# precompiled big-endian int16 formats by count: these run twice per loop tick
_INT16 = tuple(struct.Struct(f">{n}h") for n in range(9))


def _int16_struct(n: int) -> struct.Struct:
    return _INT16[n] if n < 9 else struct.Struct(f">{n}h")


def checksum(body: bytes | bytearray | memoryview) -> int:
    """XOR of the command byte and every payload byte (header, id and LEN excluded)."""
    return reduce(xor, body, 0)


def encode(cmd: int, payload: bytes = b"", device_id: int = 1) -> bytes:
    """A complete frame ``:: id LEN cmd payload chk``."""
    if not 0 <= device_id <= 255 or not 0 <= cmd <= 255:
        raise ValueError(f"device id {device_id} / command {cmd} must be one byte")
    length = len(payload) + 2
    if length > 255:
        raise ValueError(f"payload of {len(payload)} bytes does not fit a frame")
    return b"::%c%c%c%b%c" % (device_id, length, cmd, payload, reduce(xor, payload, cmd))


def pack_int16(*values: int) -> bytes:
    """Big-endian signed 16-bit values (ValueError outside -32768..32767)."""
    try:
        return _int16_struct(len(values)).pack(*values)
    except struct.error as exc:
        raise ValueError(f"not int16: {values}") from exc


def unpack_int16(payload: bytes, count: int | None = None) -> tuple[int, ...]:
    """Big-endian signed 16-bit values; FrameError if the payload has the wrong size."""
    n = len(payload) // 2 if count is None else count
    if len(payload) != 2 * n:
        raise FrameError(f"expected {2 * n} payload bytes of int16, got {len(payload)}")
    return (_INT16[n] if n < 9 else _int16_struct(n)).unpack(payload)


# --------------------------------------------------------------------------- requests (host)


def ping(device_id: int = 1) -> bytes:
    """CMD_PING; the legacy reply is the same six bytes."""
    return encode(CMD_PING, b"", device_id)


def activate(on: bool = True, device_id: int = 1) -> bytes:
    """CMD_ACTIVATE with 0x03 (motors on) or 0x00 (off). No reply."""
    return encode(CMD_ACTIVATE, b"\x03" if on else b"\x00", device_id)


def deactivate(device_id: int = 1) -> bytes:
    """CMD_ACTIVATE with 0x00. No reply."""
    return activate(False, device_id)


def get_activate(device_id: int = 1) -> bytes:
    """CMD_GET_ACTIVATE; reply payload is the state byte (bit 0 = motor on)."""
    return encode(CMD_GET_ACTIVATE, b"", device_id)


def set_inputs(ref1: int, ref2: int = 0, device_id: int = 1) -> bytes:
    """CMD_SET_INPUTS with two int16 references in wire ticks. No reply."""
    return encode(CMD_SET_INPUTS, pack_int16(ref1, ref2), device_id)


# Enough zero bytes to end any frame a writer was cut off in: the device's receive state
# machine reads LEN <= 128 bytes after a header, and outside a frame zeros are skipped (a zero
# ID byte then a zero LEN is a frame it drops). docs/protocol-qb.md §2.3.
RESYNC = bytes(MAX_LEN)


def open_burst(device_id: int = 1) -> bytes:
    """What the guardian writes first when it acts: the resync run, then the open command."""
    return RESYNC + set_inputs(0, 0, device_id)


def get_inputs(device_id: int = 1) -> bytes:
    """CMD_GET_INPUTS; reply: two int16 references after clamping."""
    return encode(CMD_GET_INPUTS, b"", device_id)


def get_measurements(device_id: int = 1) -> bytes:
    """CMD_GET_MEASUREMENTS; reply: three int16 encoder positions."""
    return encode(CMD_GET_MEASUREMENTS, b"", device_id)


def get_currents(device_id: int = 1) -> bytes:
    """CMD_GET_CURRENTS; reply: two int16 currents (mA)."""
    return encode(CMD_GET_CURRENTS, b"", device_id)


def get_curr_and_meas(device_id: int = 1) -> bytes:
    """CMD_GET_CURR_AND_MEAS; reply: two int16 currents then three int16 positions."""
    return encode(CMD_GET_CURR_AND_MEAS, b"", device_id)


def get_param_list(device_id: int = 1) -> bytes:
    """CMD_GET_PARAM_LIST index 0: read the whole list (one long packet back)."""
    return encode(CMD_GET_PARAM_LIST, b"\x00\x00", device_id)


def set_param(index: int, values: bytes, device_id: int = 1) -> bytes:
    """CMD_GET_PARAM_LIST with index k > 0: set parameter k to ``values`` (big-endian bytes).

    Legacy firmware sends no reply and keeps the change in RAM until CMD_STORE_PARAMS.
    """
    if not 0 < index <= 0xFFFF:
        raise ValueError(f"parameter index {index} must be 1..65535")
    return encode(CMD_GET_PARAM_LIST, struct.pack(">H", index) + values, device_id)


def set_position_limits(q_min: int, q_max: int, device_id: int = 1) -> bytes:
    """Set parameter 11 (position limits, int32 inf/sup, wire ticks)."""
    return set_param(PARAM_POS_LIMITS, struct.pack(">2i", q_min, q_max), device_id)


def store_params(device_id: int = 1) -> bytes:
    """CMD_STORE_PARAMS; ACK after the EEPROM write (0.1-1 s)."""
    return encode(CMD_STORE_PARAMS, b"", device_id)


def get_info(info_type: int = 0, device_id: int = 1) -> bytes:
    """CMD_GET_INFO; legacy reply is unframed ASCII (read until the line goes quiet)."""
    return encode(CMD_GET_INFO, struct.pack(">H", info_type), device_id)


def hand_calibrate(speed: int, repetitions: int, device_id: int = 1) -> bytes:
    """CMD_HAND_CALIBRATE: open/close cycles; (-1, -1) stops."""
    return encode(CMD_HAND_CALIBRATE, pack_int16(speed, repetitions), device_id)


def set_baudrate(divider: int, device_id: int = 1) -> bytes:
    """CMD_SET_BAUDRATE: 3 -> 2 Mbaud, 13 -> 460.8 kbaud. No reply; switches at once."""
    return encode(CMD_SET_BAUDRATE, bytes((divider,)), device_id)


# --------------------------------------------------------------------------- frames


class Frame(NamedTuple):
    """One checked frame: the byte at offset 4 (command, or ACK value on legacy ACKs).

    A NamedTuple rather than a frozen dataclass: made once per reply at up to 1 kHz."""

    device_id: int
    command: int
    payload: bytes

    def to_bytes(self) -> bytes:
        """The frame on the wire."""
        return encode(self.command, self.payload, self.device_id)


@dataclass
class DecoderStats:
    """What a decoder threw away."""

    frames: int = 0
    bad_checksum: int = 0
    bad_length: int = 0
    skipped_bytes: int = 0  # garbage before a header
    info_queries: int = 0


@dataclass(frozen=True, slots=True)
class InfoQuery:
    """The raw ``?\\r\\n`` string seen by a device-side decoder."""


class FrameDecoder:
    """Incremental decoder: feed bytes, get complete checked frames.

    Resynchronisation: anything before ``::`` is skipped; a header with LEN <= 1 or > 128 is
    dropped and a frame with a bad checksum is counted; neither is ever returned. On the host
    (``device_side=False``) the search restarts one byte after the dropped header, so a good
    frame that a truncated one swallowed (or a run of ``:::``) is still found. On the device
    side the dropped bytes are consumed as the firmware's receive state machine does, and the
    raw ``?\\r\\n`` info query is reported as :class:`InfoQuery`.
    """

    def __init__(self, *, device_side: bool = False) -> None:
        self._buf = bytearray()
        self._device_side = device_side
        self.stats = DecoderStats()

    def reset(self) -> None:
        """Forget buffered bytes (after flushing the port)."""
        self._buf.clear()

    @property
    def buffered(self) -> int:
        """Bytes held waiting for the rest of a frame."""
        return len(self._buf)

    def needed(self) -> int:
        """How many more bytes complete the next frame at best (>= 1): read exactly these."""
        buf = self._buf
        if len(buf) < 4 or buf[0] != 0x3A or buf[1] != 0x3A:
            return max(1, 4 - len(buf))
        length = buf[3]
        if length < MIN_LEN or length > MAX_LEN:
            return 1
        return max(1, 4 + length - len(buf))

    def give_up_partial(self) -> list[Frame | InfoQuery]:
        """The line went quiet inside a frame: its header was probably garbage. Drop one byte
        and parse the rest (a real reply it swallowed comes out)."""
        if not self._buf:
            return []
        del self._buf[:1]
        self.stats.skipped_bytes += 1
        return self.feed(b"")

    def feed(self, data: bytes | bytearray) -> list[Frame | InfoQuery]:
        """Append ``data``; return every complete good frame (and info queries, device side)."""
        buf = self._buf
        # fast path: exactly one good frame (the driver reads header, then LEN bytes)
        if not buf:
            whole = data
        elif len(buf) == 4:
            whole = bytes(buf) + data
        else:
            whole = None
        if whole is not None and len(whole) >= 6 and whole[0] == 0x3A and whole[1] == 0x3A:
            length = whole[3]
            if MIN_LEN <= length <= MAX_LEN and len(whole) == 4 + length:
                body = whole[4:-1]
                if reduce(xor, body, 0) == whole[-1]:  # checksum(), without the call
                    buf.clear()
                    self.stats.frames += 1
                    return [Frame(whole[2], body[0], bytes(body[1:]))]
        buf += data
        out: list[Frame | InfoQuery] = []
        stats = self.stats
        while True:
            start = buf.find(HEADER)
            if self._device_side:
                q = buf.find(INFO_QUERY)
                if q >= 0 and (start < 0 or q < start):
                    stats.skipped_bytes += q
                    del buf[: q + len(INFO_QUERY)]
                    stats.info_queries += 1
                    out.append(InfoQuery())
                    continue
            if start < 0:
                # keep a trailing ':' (half a header) and, device side, '?' / '?\r'
                keep = 0
                if buf.endswith(b":"):
                    keep = 1
                if self._device_side:
                    if buf.endswith(b"?\r"):
                        keep = 2
                    elif buf.endswith(b"?"):
                        keep = max(keep, 1)
                stats.skipped_bytes += len(buf) - keep
                del buf[: len(buf) - keep]
                return out
            if start:
                stats.skipped_bytes += start
                del buf[:start]
            if len(buf) < 4:
                return out
            length = buf[3]
            if length < MIN_LEN or length > MAX_LEN:
                stats.bad_length += 1
                del buf[: 4 if self._device_side else 1]  # host: ':::' may hide the real header
                continue
            end = 4 + length
            if len(buf) < end:
                return out
            body = buf[4 : end - 1]
            if checksum(body) != buf[end - 1]:
                stats.bad_checksum += 1
                del buf[: end if self._device_side else 1]
                continue
            out.append(Frame(buf[2], body[0], bytes(body[1:])))
            stats.frames += 1
            del buf[:end]


# --------------------------------------------------------------------------- replies (host)


def is_ack(frame: Frame, request_cmd: int) -> bool | None:
    """True/False for an ACK OK/ERROR reply to ``request_cmd``; None if it is not an ACK.

    Legacy: ``:: id 02 v v`` (no command echo). 7.x: ``:: id 03 cmd v chk``.
    """
    if not frame.payload and frame.command in (ACK_OK, ACK_ERROR):
        return frame.command == ACK_OK
    if frame.command == request_cmd and len(frame.payload) == 1:
        return frame.payload[0] == ACK_OK
    return None


def decode_ping(frame: Frame) -> int | None:
    """Serial number of a 7.1+ ping reply, None for the legacy empty reply."""
    if frame.command != CMD_PING:
        raise FrameError(f"not a ping reply (command {frame.command})")
    if not frame.payload:
        return None
    if len(frame.payload) != 4:
        raise FrameError(f"ping reply payload of {len(frame.payload)} bytes")
    return int.from_bytes(frame.payload, "big")


def _expect(frame: Frame, cmd: int, size: int) -> bytes:
    if frame.command != cmd:
        raise FrameError(f"expected reply to command {cmd}, got {frame.command}")
    if len(frame.payload) != size:
        raise FrameError(f"reply to command {cmd}: {len(frame.payload)} bytes, want {size}")
    return frame.payload


def decode_activate(frame: Frame) -> int:
    """The activation state byte (treat ``& 1`` as motor on)."""
    return _expect(frame, CMD_GET_ACTIVATE, 1)[0]


def decode_inputs(frame: Frame) -> tuple[int, int]:
    """The two references (wire ticks) as the device holds them."""
    a, b = unpack_int16(_expect(frame, CMD_GET_INPUTS, 4), 2)
    return a, b


def decode_measurements(frame: Frame) -> tuple[int, ...]:
    """Encoder positions (1-4 int16; index 0 is the hand closure)."""
    if frame.command != CMD_GET_MEASUREMENTS:
        raise FrameError(f"expected measurements, got command {frame.command}")
    n, odd = divmod(len(frame.payload), 2)
    if odd or not 1 <= n <= 4:
        raise FrameError(f"measurements payload of {len(frame.payload)} bytes")
    return unpack_int16(frame.payload, n)


def decode_currents(frame: Frame) -> tuple[int, int]:
    """Motor currents in mA (index 0 is the SoftHand's motor)."""
    a, b = unpack_int16(_expect(frame, CMD_GET_CURRENTS, 4), 2)
    return a, b


def decode_curr_and_meas(frame: Frame) -> tuple[tuple[int, int], tuple[int, int, int]]:
    """((current1, current2) mA, (pos1, pos2, pos3) ticks)."""
    if frame.command != CMD_GET_CURR_AND_MEAS or len(frame.payload) != 10:
        _expect(frame, CMD_GET_CURR_AND_MEAS, 10)  # raises, naming what is wrong
    v = _INT16[5].unpack(frame.payload)
    return (v[0], v[1]), (v[2], v[3], v[4])


# --------------------------------------------------------------------------- parameter list


@dataclass(frozen=True, slots=True)
class Param:
    """One parameter slot: type code, values, and its ASCII label."""

    index: int
    type_code: int
    values: tuple[int | float | str, ...]
    label: str


@dataclass(frozen=True, slots=True)
class ParamList:
    """The parsed parameter list, by 1-based parameter index."""

    params: dict[int, Param] = field(default_factory=dict)

    def values(self, index: int) -> tuple[int | float | str, ...]:
        """Values of parameter ``index``; FrameError naming it if the device lacks it."""
        try:
            return self.params[index].values
        except KeyError:
            raise FrameError(f"parameter {index} missing from the list") from None

    @property
    def position_limits(self) -> tuple[int, int]:
        """Parameter 11: (inf, sup) in wire ticks."""
        v = self.values(PARAM_POS_LIMITS)
        if len(v) < 2:
            raise FrameError("parameter 11 (position limits) has fewer than 2 values")
        return int(v[0]), int(v[1])

    @property
    def current_limit(self) -> int | None:
        """Parameter 13: the motor current limit in mA, or None when the device lacks it."""
        param = self.params.get(PARAM_CURRENT_LIMIT)
        return int(param.values[0]) if param is not None and param.values else None

    @property
    def resolutions(self) -> tuple[int, ...]:
        """Parameter 7: resolution shift per sensor."""
        return tuple(int(x) for x in self.values(PARAM_RESOLUTIONS))

    def find(self, label_part: str) -> Param | None:
        """The first parameter whose label contains ``label_part`` (ids >= 14 vary)."""
        low = label_part.lower()
        return next((p for p in self.params.values() if low in p.label.lower()), None)


def _decode_values(type_code: int, count: int, raw: bytes) -> tuple[int | float | str, ...]:
    fmt, size = PARAM_TYPES[type_code]
    if fmt == "s":
        return (raw[:count].decode("ascii", "replace"),)
    return struct.unpack(f">{count}{fmt}", raw[: count * size])


def encode_param_slot(
    type_code: int, values: tuple[int | float | str, ...], label: str
) -> bytes:
    """One 50-byte slot: type, count, big-endian values, NUL-padded ASCII label."""
    fmt, size = PARAM_TYPES[type_code]
    if fmt == "s":
        text = str(values[0]).encode("ascii")
        data = bytes((type_code, len(text))) + text
    else:
        data = bytes((type_code, len(values))) + struct.pack(f">{len(values)}{fmt}", *values)
    data += label.encode("ascii")
    if len(data) > PARAM_SLOT_BYTES:
        raise ValueError(f"parameter slot {label!r} longer than {PARAM_SLOT_BYTES} bytes")
    return data.ljust(PARAM_SLOT_BYTES, b"\x00")


def parse_param_list(packet: bytes) -> ParamList:
    """Parse a legacy long param-list packet (header included; its LEN byte is ignored).

    ``packet`` is everything read until the line went quiet. The checksum is the XOR of
    every byte from the command byte up to the last one, which it must equal.
    """
    if len(packet) < 7 or packet[:2] != HEADER:
        raise FrameError(f"param list: {len(packet)} bytes without a header")
    body = packet[4:]
    if body[0] != CMD_GET_PARAM_LIST:
        raise FrameError(f"param list: command byte {body[0]}")
    if checksum(body[:-1]) != body[-1]:
        raise FrameError("param list: bad checksum")
    n = body[1]
    if 2 + PARAM_SLOT_BYTES * n > len(body) - 1:
        raise FrameError(f"param list: {n} parameters do not fit {len(body)} bytes")
    params: dict[int, Param] = {}
    for k in range(1, n + 1):
        slot = body[2 + PARAM_SLOT_BYTES * (k - 1) : 2 + PARAM_SLOT_BYTES * k]
        type_code, count = slot[0], slot[1]
        if type_code not in PARAM_TYPES:
            raise FrameError(f"param list: parameter {k} has unknown type {type_code}")
        size = PARAM_TYPES[type_code][1]
        if 2 + count * size > PARAM_SLOT_BYTES:
            raise FrameError(f"param list: parameter {k} count {count} overflows its slot")
        values = _decode_values(type_code, count, slot[2 : 2 + count * size])
        label = slot[2 + count * size :].split(b"\x00", 1)[0].decode("ascii", "replace")
        params[k] = Param(k, type_code, values, label.strip())
    return ParamList(params)


def encode_param_list(slots: list[bytes], menus: list[bytes], device_id: int = 1) -> bytes:
    """Device side: the long packet; LEN is the true length cut to 8 bits, as legacy FW does."""
    body = bytes((CMD_GET_PARAM_LIST, len(slots))) + b"".join(slots)
    body += b"".join(m.ljust(MENU_BYTES, b"\x00")[:MENU_BYTES] for m in menus)
    body += bytes((checksum(body),))
    return HEADER + bytes((device_id, len(body) & 0xFF)) + body


# --------------------------------------------------------------------------- device side


def legacy_ack(ok: bool = True, device_id: int = 1) -> bytes:
    """``:: id 02 v v`` — legacy ACK, the command is not echoed."""
    v = ACK_OK if ok else ACK_ERROR
    return HEADER + bytes((device_id, 2, v, v))


def reply(cmd: int, payload: bytes = b"", device_id: int = 1) -> bytes:
    """A data reply echoing the request's command."""
    return encode(cmd, payload, device_id)


def reply_int16(cmd: int, values: tuple[int, ...], device_id: int = 1) -> bytes:
    """A data reply of int16 values, each clipped to the int16 range as the device's are."""
    n = len(values)
    try:
        payload = (_INT16[n] if n < 9 else _int16_struct(n)).pack(*values)
    except struct.error:
        payload = pack_int16(*(max(-32768, min(32767, int(v))) for v in values))
    return encode(cmd, payload, device_id)


def parse_int16_request(frame: Frame, count: int) -> tuple[int, ...]:
    """The int16 arguments of a request (e.g. SET_INPUTS); FrameError on a short payload."""
    return unpack_int16(frame.payload, count)
