"""Property tests: whatever bytes arrive, the qb decoder raises nothing but FrameError, never
yields a frame whose checksum is wrong, and finds the next good frame.

The checks judge a decoded frame by the bytes that arrived, with the protocol's rule written
out here (XOR of the command and payload bytes), never by re-encoding it: ``to_bytes()``
recomputes the checksum, so it would agree with any frame. The number of examples comes from
the hypothesis profile of HANDSHAKE_CI_SCALE (tests/conftest.py).
"""

from __future__ import annotations

from functools import reduce
from operator import xor

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from hardware.base import FrameError
from hardware.qb import codec
from tests.conftest import FUZZ

pytestmark = pytest.mark.slow


def arrived_checksum_ok(source: bytes, f: codec.Frame) -> bool:
    """Whether ``source`` holds ``f`` as a whole frame whose checksum byte, as it arrived, is
    the XOR of its command and payload bytes as they arrived."""
    head = b"::" + bytes((f.device_id, len(f.payload) + 2, f.command)) + f.payload
    start = source.find(head)
    while start >= 0:
        end = start + len(head)
        body = source[start + 4 : end]  # command + payload, from the wire
        if end < len(source) and source[end] == reduce(xor, body, 0):
            return True
        start = source.find(head, start + 1)
    return False


def frames_are_sound(frames: list, source: bytes) -> None:
    """Every frame is a whole frame of the input with the checksum it arrived with correct."""
    for f in frames:
        assert isinstance(f, codec.Frame)
        assert arrived_checksum_ok(source, f), f"{f} passed without a valid checksum in {source!r}"


def test_the_soundness_check_rejects_a_frame_whose_checksum_arrived_wrong():
    wire = bytearray(codec.encode(0x07, b"\x01\x02", 1))
    good = codec.Frame(1, 0x07, b"\x01\x02")
    frames_are_sound([good], bytes(wire))
    wire[-1] ^= 0x01
    with pytest.raises(AssertionError, match="without a valid checksum"):
        frames_are_sound([good], bytes(wire))
    with pytest.raises(AssertionError):
        frames_are_sound([codec.Frame(2, 0x07, b"\x01\x02")], codec.encode(0x07, b"\x01\x02", 1))


@st.composite
def good_frames(draw) -> bytes:
    cmd = draw(st.integers(0, 255))
    payload = draw(st.binary(max_size=20))
    device_id = draw(st.integers(0, 255))
    return codec.encode(cmd, payload, device_id)


def feed_in_chunks(dec: codec.FrameDecoder, data: bytes, cuts: list[int]) -> list:
    out, last = [], 0
    for cut in sorted(c % (len(data) + 1) for c in cuts) + [len(data)]:
        out += dec.feed(data[last:cut])
        last = cut
    return out


@FUZZ
@given(st.binary(max_size=400), st.lists(st.integers(0, 400), max_size=8))
def test_random_bytes_yield_only_checksummed_frames(data: bytes, cuts: list[int]) -> None:
    for device_side in (False, True):
        dec = codec.FrameDecoder(device_side=device_side)
        frames = feed_in_chunks(dec, data, cuts)
        frames_are_sound([f for f in frames if isinstance(f, codec.Frame)], data)


@FUZZ
@given(good_frames(), st.integers(0, 1000), st.integers(0, 7))
def test_a_bit_flip_in_command_payload_or_checksum_yields_no_frame(
    frame: bytes, where: int, bit: int
) -> None:
    i = 4 + where % (len(frame) - 4)
    damaged = bytearray(frame)
    damaged[i] ^= 1 << bit
    frames = codec.FrameDecoder().feed(bytes(damaged))
    # only a smaller, valid frame embedded in the payload may come out, never the damaged one
    frames_are_sound(frames, bytes(damaged))
    assert all(len(f.to_bytes()) < len(frame) for f in frames)


@FUZZ
@given(good_frames(), st.integers(1, 1000))
def test_a_truncated_frame_yields_nothing(frame: bytes, cut: int) -> None:
    part = frame[: cut % len(frame)]
    frames = codec.FrameDecoder().feed(part)
    frames_are_sound(frames, part)
    assert all(len(f.to_bytes()) < len(frame) for f in frames)


@FUZZ
@given(st.binary(max_size=200), good_frames(), st.lists(st.integers(0, 1000), max_size=6))
def test_resynchronises_on_the_next_good_frame_after_garbage(
    garbage: bytes, frame: bytes, cuts: list[int]
) -> None:
    # A frame with "::" inside it can make a periodic stream that is honestly ambiguous
    # (b"::\x00\x04::::" repeated is also a valid 62-byte frame); the driver never meets one
    # because it resets the decoder before each request, so its reply starts at offset 0.
    assume(codec.HEADER not in frame[1:])
    # a false frame inside the garbage can swallow at most 4 + 128 bytes of what follows
    copies = 2 + (4 + codec.MAX_LEN) // len(frame)
    stream = garbage + frame * copies
    dec = codec.FrameDecoder()
    frames = feed_in_chunks(dec, stream, cuts)
    frames_are_sound(frames, stream)
    assert frame in [f.to_bytes() for f in frames]


def no_header_byte(data: bytes) -> bytes:
    """``data`` without ':' bytes, so noise cannot begin a false frame."""
    return data.replace(b":", b"")


@FUZZ
@given(st.lists(st.tuples(good_frames(), st.binary(max_size=12), st.booleans()), max_size=10))
def test_interleaved_good_and_damaged_frames_never_pass_a_bad_checksum(parts) -> None:
    # Noise without ':' and frames without '::' after their header cannot start a false frame,
    # so every good frame must come through, and nothing else.
    stream = bytearray()
    sent_good: list[bytes] = []
    for frame, noise, damage in parts:
        assume(codec.HEADER not in frame[1:])
        if damage:
            bad = bytearray(frame)
            bad[-1] ^= 0xFF if bad[-1] ^ 0xFF != ord(":") else 0xFE  # checksum wrong, not ':'
            stream += bad
        else:
            sent_good.append(frame)
            stream += frame
        stream += no_header_byte(noise)
    dec = codec.FrameDecoder()
    frames = dec.feed(bytes(stream))
    while dec.buffered:  # the line went quiet: what a damaged frame's length still held back
        frames += dec.give_up_partial()
    frames_are_sound(frames, bytes(stream))
    assert [f.to_bytes() for f in frames] == sent_good
    assert dec.stats.bad_checksum == sum(damage for _, _, damage in parts)


@FUZZ
@given(st.binary(max_size=700))
def test_param_list_parser_raises_only_frame_error(data: bytes) -> None:
    for packet in (data, b"::\x01\x00\x0c" + data):
        try:
            codec.parse_param_list(packet)
        except FrameError:
            pass


@FUZZ
@given(st.binary(max_size=24), st.integers(0, 255))
def test_reply_decoders_raise_only_frame_error(payload: bytes, cmd: int) -> None:
    f = codec.Frame(1, cmd, payload)
    decoders = (
        codec.decode_activate, codec.decode_inputs, codec.decode_measurements,
        codec.decode_currents, codec.decode_curr_and_meas, codec.decode_ping,
    )  # fmt: skip
    for decode in decoders:
        try:
            decode(f)
        except FrameError:
            pass
