"""The sample-line fast paths of the FSR codec agree with the general decoder on any bytes."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.base import FrameError
from hardware.fsr import codec

u32 = st.integers(0, codec.U32 - 1)
counts = st.integers(0, 1023)
lines = st.builds(
    codec.encode_data, u32, u32,
    st.one_of(st.tuples(counts, counts, counts), st.tuples(counts, counts, counts, counts)),
)


def outcome(fn, line: bytes):
    try:
        return fn(line)
    except FrameError:
        return "error"


@st.composite
def damaged(draw) -> bytes:
    """A good sample line, maybe with bytes replaced, inserted or cut (its '\\n' too)."""
    line = bytearray(draw(lines))
    for _ in range(draw(st.integers(0, 3))):
        i = draw(st.integers(0, len(line)))
        what = draw(st.sampled_from(["replace", "insert", "cut"]))
        byte = draw(st.sampled_from(b"0123456789ABCDEF,$*\r\n -+_Dx\x00\xff"))
        if what == "insert" or i == len(line):
            line.insert(i, byte)
        elif what == "replace":
            line[i] = byte
        else:
            del line[i]
    if draw(st.booleans()):
        line += b"9" * draw(st.integers(0, 60))  # long lines cross MAX_LINE
    return bytes(line)


@settings(max_examples=600, deadline=None)
@given(damaged())
def test_decode_line_equals_the_general_decoder(line: bytes) -> None:
    assert outcome(codec.decode_line, line) == outcome(codec._decode_general, line)


@settings(max_examples=300, deadline=None)
@given(damaged())
def test_a_whole_line_read_decodes_as_byte_by_byte(line: bytes) -> None:
    whole, bytewise = codec.FrameDecoder(), codec.FrameDecoder()
    got = whole.feed(line)
    one = [f for b in line for f in bytewise.feed(bytes((b,)))]
    assert got == one and whole.corrupt == bytewise.corrupt
