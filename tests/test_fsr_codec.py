"""The sensor-board frame codec: exact bytes, and robustness against any damage on the wire."""

# not timing: pure codec tests; 'simavr' is only in a test's name
from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hardware.base import FrameError
from hardware.fsr import codec
from tests.conftest import FUZZ

counts = st.integers(0, codec.ADC_MAX)
u32 = st.integers(0, codec.U32 - 1)
data_frames = st.builds(
    codec.DataFrame, u32, u32, st.one_of(st.tuples(counts, counts, counts),
                                         st.tuples(counts, counts, counts, counts))
)
replies = st.one_of(
    st.builds(lambda t, s: codec.Reply("P", (str(t), str(s))), u32, u32),
    st.builds(lambda r: codec.Reply("R", (str(r),)), st.integers(1, 200)),
    st.builds(lambda v: codec.Reply("S", (str(v),)), st.integers(0, 1)),
    st.builds(lambda c: codec.Reply("C", (str(c),)), st.integers(3, 4)),
    st.builds(lambda k: codec.Reply("K", (str(k),)), st.integers(0, codec.MAX_BEACON_HZ)),
    st.sampled_from([codec.Reply("E", ("rate",)), codec.Reply("E", ("command",))]),
    st.builds(codec.Banner, st.sampled_from(["1.0.0", "2.3.4"]), st.integers(1, 200),
              st.integers(3, 4)),
)
beacons = st.builds(codec.Beacon, u32)
frames = st.one_of(data_frames, beacons, replies)


def test_crc_is_ccitt_false_as_the_firmware_computes_it():
    assert codec.crc16(b"123456789") == 0x29B1  # the standard check value of CRC-16/CCITT-FALSE


def test_banner_bytes_match_what_the_real_firmware_sent_in_simavr():
    assert codec.encode_banner("1.1.0", 100, 3) == b"$B,fsr_board,1.1.0,100,3*0C7F\n"
    assert codec.decode_line(b"$D,1,10428,204,511,1020*3B2F\n") == codec.DataFrame(
        1, 10428, (204, 511, 1020)
    )


def test_beacon_bytes_match_what_the_real_firmware_sent_in_simavr():
    assert codec.encode_beacon(583152) == b"$T,583152*0235\n"
    assert codec.decode_line(b"$T,583152*0235\n") == codec.Beacon(583152)
    assert codec.beacon_size(codec.Beacon(583152)) == len(b"$T,583152*0235\n")
    assert codec.decode_line(b"$K,500*" + b"%04X\n" % codec.crc16(b"K,500")) == codec.Reply(
        "K", ("500",))


def test_commands_are_plain_lines():
    assert codec.encode_command("R", 100) == b"R100\n"
    assert codec.encode_command("K", 500) == b"K500\n"
    assert codec.encode_command("S", 0) == b"S0\n"
    assert codec.encode_command("P") == b"P\n"
    with pytest.raises(FrameError):
        codec.encode_command("X")


@given(frames)
def test_every_frame_round_trips(frame):
    line = codec.encode(frame)
    assert line.startswith(b"$") and line.endswith(b"\n") and len(line) <= codec.MAX_LINE
    assert codec.decode_line(line) == frame


@pytest.mark.parametrize(
    "line",
    [
        b"$D,1,2,3,4,5*cbcd",  # lower-case hex: one bit flip away from the upper-case digits
        b"$D,1,2,3,4,5*CBCE",
        b"$D,1,2,3,4*" + b"%04X" % codec.crc16(b"D,1,2,3,4"),  # two readings
        b"$D,1,2,3,4,1024*" + b"%04X" % codec.crc16(b"D,1,2,3,4,1024"),  # 11-bit reading
        b"$D,+1,2,3,4,5*" + b"%04X" % codec.crc16(b"D,+1,2,3,4,5"),  # a sign int() would take
        b"$X,1*" + b"%04X" % codec.crc16(b"X,1"),
        b"$T,1,2*" + b"%04X" % codec.crc16(b"T,1,2"),  # a beacon carries one number
        b"$T,4294967296*" + b"%04X" % codec.crc16(b"T,4294967296"),  # past 32 bits
        b"D,1,2,3,4,5*CBCD",
        b"",
    ],
)
def test_malformed_lines_raise_frame_error(line):
    with pytest.raises(FrameError):
        codec.decode_line(line)


def test_encoders_refuse_values_the_wire_cannot_carry():
    with pytest.raises(FrameError):
        codec.encode_data(codec.U32, 0, (0, 0, 0))
    with pytest.raises(FrameError):
        codec.encode_data(0, 0, (0, 0, 1024))
    with pytest.raises(FrameError):
        codec.encode_beacon(codec.U32)


@given(st.lists(frames, min_size=1, max_size=20), st.lists(st.integers(1, 40), max_size=30))
def test_chunking_does_not_change_what_is_decoded(sent, cuts):
    stream = b"".join(codec.encode(f) for f in sent)
    decoder, got, pos = codec.FrameDecoder(), [], 0
    for cut in cuts:
        got += decoder.feed(stream[pos : pos + cut])
        pos += cut
    got += decoder.feed(stream[pos:])
    assert got == sent
    assert decoder.corrupt == 0


@pytest.mark.slow
@FUZZ
@given(st.binary(max_size=600))
def test_random_bytes_never_raise_and_yield_only_frames_present_in_them(noise):
    decoder = codec.FrameDecoder()
    for frame in decoder.feed(noise) + decoder.feed(b"\n"):
        assert codec.encode(frame).rstrip(b"\n") in noise


def _damage(draw, line: bytes) -> bytes:
    """Damage inside the frame proper: touching only its '\\n' can leave a valid frame that the
    next line's leading newline terminates."""
    kind = draw(st.sampled_from(["flip", "truncate", "insert", "drop"]))
    last = len(line) - 2  # the last byte before the newline
    if kind == "flip":
        i = draw(st.integers(0, len(line) - 1))
        return line[:i] + bytes([line[i] ^ (1 << draw(st.integers(0, 7)))]) + line[i + 1 :]
    if kind == "truncate":
        return line[: draw(st.integers(0, last))]
    if kind == "insert":
        i = draw(st.integers(1, last))
        return line[:i] + draw(st.binary(min_size=1, max_size=12)) + line[i:]
    i = draw(st.integers(0, last))
    return line[:i] + line[i + 1 :]


@st.composite
def damaged_streams(draw):
    """(bytes on the wire, the frames sent intact, the intact frames after the last damage,
    every frame sent)."""
    sent = draw(st.lists(data_frames, min_size=2, max_size=25, unique_by=lambda f: f.seq))
    wire, intact, tail = [], [], []
    for frame in sent:
        line = codec.encode(frame)
        if draw(st.booleans()):
            wire.append(line)
            intact.append(frame)
            tail.append(frame)
        else:
            wire.append(_damage(draw, line))
            tail = []
        if draw(st.integers(0, 5)) == 0:  # noise between frames, interleaved from elsewhere
            wire.append(draw(st.binary(max_size=30)))
            tail = []
    good = codec.DataFrame(codec.U32 - 1, 7, (1, 2, 3))  # a final good frame after a newline
    wire.append(b"\n" + codec.encode(good))
    return b"".join(wire), intact + [good], tail + [good], [*sent, good]


@pytest.mark.slow
@FUZZ
@given(damaged_streams(), st.integers(1, 64))
def test_damaged_streams_yield_no_corrupt_sample_and_resync_on_the_next_good_frame(case, chunk):
    wire, intact, tail, sent = case
    decoder = codec.FrameDecoder()
    got = []
    for i in range(0, len(wire), chunk):
        got += decoder.feed(wire[i : i + chunk])
    data = [f for f in got if isinstance(f, codec.DataFrame)]
    # no corrupt sample: every frame decoded is one that was sent, byte for byte (damage that
    # only added bytes before a frame, e.g. a second '$', leaves the frame itself intact)
    assert all(f in sent for f in data)
    assert data[-len(tail) :] == tail  # every good frame after the last damage comes through
    if len(data) < len(intact):
        assert decoder.corrupt > 0


@pytest.mark.slow
@FUZZ
@given(data_frames, st.data())
def test_a_single_bit_flip_anywhere_is_always_caught(frame, data):
    line = codec.encode(frame)
    i = data.draw(st.integers(0, len(line) - 1))
    bit = data.draw(st.integers(0, 7))
    flipped = line[:i] + bytes([line[i] ^ (1 << bit)]) + line[i + 1 :]
    decoder = codec.FrameDecoder()
    got = decoder.feed(flipped) + decoder.feed(b"\n")
    assert got == []
    assert decoder.corrupt >= 1
