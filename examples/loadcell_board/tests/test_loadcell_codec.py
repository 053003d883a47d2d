"""The frame, byte for byte (golden bytes worked out from docs/devices.md's layout), and the
incremental decoder that drops and counts whatever is not a valid frame."""

from __future__ import annotations

import binascii

import pytest
from handshake_loadcell_board import codec
from hypothesis import given
from hypothesis import strategies as st

# seq 1, t_us 1000, 2500 mN: A5 5A 'D' | 01 00 | E8 03 00 00 | C4 09 00 00 | CRC 7D FF
SAMPLE = bytes.fromhex("a55a44 0100 e8030000 c4090000 7dff")
# firmware 1.0.0, 80 Hz, gain 128: A5 5A 'B' 'L' 'C' | 01 00 00 | 50 | 80 | CRC 59 56
BANNER = bytes.fromhex("a55a42 4c43 010000 50 80 5956")
FAULT = bytes.fromhex("a55a45 01 17ff")


def test_the_checksum_is_crc16_ccitt_false() -> None:
    assert codec.crc16(b"123456789") == 0x29B1  # the catalogue's check value


def test_a_sample_frame_is_these_fifteen_bytes() -> None:
    assert codec.encode_sample(1, 1000, 2500) == SAMPLE
    assert codec.decode(SAMPLE) == codec.Sample(1, 1000, 2500)
    crc = binascii.crc_hqx(SAMPLE[2:13], 0xFFFF)
    assert SAMPLE[13:] == crc.to_bytes(2, "little")


def test_a_negative_force_and_the_largest_counters_round_trip() -> None:
    frame = codec.encode_sample(65535, 2**32 - 1, -1234)
    assert frame[9:13] == (-1234).to_bytes(4, "little", signed=True)
    assert codec.decode(frame) == codec.Sample(65535, 2**32 - 1, -1234)


def test_the_banner_and_the_fault_frame_are_these_bytes() -> None:
    assert codec.encode_banner("1.0.0", 80, 128) == BANNER
    assert codec.decode(BANNER) == codec.Banner("1.0.0", 80, 128)
    assert codec.encode_fault(codec.ERROR_NO_AMPLIFIER) == FAULT
    assert codec.decode(FAULT) == codec.BoardFault(1)


@pytest.mark.parametrize("bad", [
    SAMPLE[:-1] + bytes([SAMPLE[-1] ^ 1]),  # checksum
    SAMPLE[:5] + bytes([SAMPLE[5] ^ 0x10]) + SAMPLE[6:],  # a flipped payload bit
    b"\xa5\x5b" + SAMPLE[2:],  # sync
    SAMPLE[:14],  # short
    b"\xa5\x5aX" + SAMPLE[3:],  # unknown kind
])
def test_decode_refuses_a_damaged_frame(bad: bytes) -> None:
    with pytest.raises(codec.FrameError):
        codec.decode(bad)


def test_a_banner_of_another_board_is_refused() -> None:
    body = b"BFS\x01\x00\x00\x50\x80"
    with pytest.raises(codec.FrameError, match="not a load-cell board"):
        codec.decode(b"\xa5\x5a" + body + codec.crc16(body).to_bytes(2, "little"))


@pytest.mark.parametrize("args", [(65536, 0, 0), (0, 2**32, 0), (0, 0, 2**31), (-1, 0, 0)])
def test_values_outside_the_fields_are_not_encoded(args: tuple[int, int, int]) -> None:
    with pytest.raises(codec.FrameError):
        codec.encode_sample(*args)


def test_the_decoder_finds_frames_split_anywhere() -> None:
    stream = BANNER + SAMPLE + FAULT
    decoder = codec.FrameDecoder()
    frames = [f for byte in stream for f in decoder.feed(bytes([byte]))]
    assert frames == [codec.Banner("1.0.0", 80, 128), codec.Sample(1, 1000, 2500),
                      codec.BoardFault(1)]
    assert decoder.corrupt == 0


def test_corrupt_frames_are_counted_and_the_next_good_one_is_found() -> None:
    decoder = codec.FrameDecoder()
    torn = SAMPLE[:9]
    flipped = SAMPLE[:-1] + bytes([SAMPLE[-1] ^ 0xFF])
    frames = decoder.feed(b"noise" + SAMPLE + torn + SAMPLE + flipped + SAMPLE)
    assert frames == [codec.decode(SAMPLE)] * 3
    assert decoder.corrupt == 3  # the noise, the torn frame, the bad checksum


def test_an_a5_at_the_end_of_a_read_waits_for_its_partner() -> None:
    decoder = codec.FrameDecoder()
    assert decoder.feed(b"\x00" + SAMPLE[:1]) == []
    assert decoder.feed(SAMPLE[1:]) == [codec.decode(SAMPLE)]
    assert decoder.corrupt == 1


@given(st.binary(max_size=300), st.binary(max_size=300))
def test_fuzzed_bytes_never_raise_and_a_good_frame_after_them_is_found(
        junk: bytes, more: bytes) -> None:
    decoder = codec.FrameDecoder()
    decoder.feed(junk)
    decoder.feed(more)
    # whatever the junk left half-read, a frame after two good ones is found
    frames = decoder.feed(SAMPLE * 3)
    assert codec.decode(SAMPLE) in frames
    assert all(isinstance(f, codec.Sample | codec.Banner | codec.BoardFault) for f in frames)
