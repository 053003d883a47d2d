"""The qb codec against every example frame of docs/protocol-qb.md §3, byte for byte."""

from __future__ import annotations

import struct

import pytest

from hardware.base import FrameError
from hardware.qb import codec


def hx(text: str) -> bytes:
    return bytes.fromhex(text)


def one(data: bytes) -> codec.Frame:
    frames = codec.FrameDecoder().feed(data)
    assert len(frames) == 1
    return frames[0]


# ------------------------------------------------------- requests (protocol-qb.md §3, left side)

REQUESTS = [
    (codec.ping(1), "3A 3A 01 02 00 00"),
    (codec.activate(True, 1), "3A 3A 01 03 80 03 83"),
    (codec.deactivate(1), "3A 3A 01 03 80 00 80"),
    (codec.get_activate(1), "3A 3A 01 02 81 81"),
    (codec.set_inputs(9500, 0, 1), "3A 3A 01 06 82 25 1C 00 00 BB"),
    (codec.get_measurements(1), "3A 3A 01 02 84 84"),
    (codec.get_currents(1), "3A 3A 01 02 85 85"),
    (codec.get_curr_and_meas(1), "3A 3A 01 02 86 86"),
    (codec.get_inputs(1), "3A 3A 01 02 83 83"),
    (codec.get_param_list(1), "3A 3A 01 04 0C 00 00 0C"),
    (codec.get_info(0, 1), "3A 3A 01 04 06 00 00 06"),
    (codec.store_params(1), "3A 3A 01 02 03 03"),
    (codec.hand_calibrate(100, 3, 1), "3A 3A 01 06 0D 00 64 00 03 6A"),
    (codec.set_position_limits(0, 19000, 1), "3A 3A 01 0C 0C 00 0B 00 00 00 00 00 00 4A 38 75"),
]


@pytest.mark.parametrize(("encoded", "expected"), REQUESTS, ids=[e for _, e in REQUESTS])
def test_request_encodes_to_reference_bytes(encoded: bytes, expected: str) -> None:
    assert encoded == hx(expected)


@pytest.mark.parametrize(("encoded", "expected"), REQUESTS, ids=[e for _, e in REQUESTS])
def test_request_decodes_back_to_itself(encoded: bytes, expected: str) -> None:
    assert one(hx(expected)).to_bytes() == encoded


# ------------------------------------------------------ replies (protocol-qb.md §3, right side)


def test_ping_legacy_reply_is_the_request_and_has_no_serial() -> None:
    f = one(hx("3A 3A 01 02 00 00"))
    assert (f.device_id, f.command, f.payload) == (1, codec.CMD_PING, b"")
    assert codec.decode_ping(f) is None
    assert codec.reply(codec.CMD_PING, b"", 1) == hx("3A 3A 01 02 00 00")


def test_ping_7x_reply_carries_a_big_endian_serial() -> None:
    f = one(codec.encode(codec.CMD_PING, (1234567890).to_bytes(4, "big"), 1))
    assert codec.decode_ping(f) == 1234567890


def test_get_activate_reply_on() -> None:
    data = hx("3A 3A 01 03 81 03 82")
    assert codec.decode_activate(one(data)) == 0x03
    assert codec.reply(codec.CMD_GET_ACTIVATE, b"\x03", 1) == data


def test_get_measurements_reply() -> None:
    data = hx("3A 3A 01 08 84 25 1C 00 00 00 00 BD")
    assert codec.decode_measurements(one(data)) == (9500, 0, 0)
    assert codec.reply_int16(codec.CMD_GET_MEASUREMENTS, (9500, 0, 0), 1) == data


def test_get_currents_reply() -> None:
    data = hx("3A 3A 01 06 85 01 5E 00 00 DA")
    assert codec.decode_currents(one(data)) == (350, 0)
    assert codec.reply_int16(codec.CMD_GET_CURRENTS, (350, 0), 1) == data


def test_get_curr_and_meas_reply() -> None:
    data = hx("3A 3A 01 0C 86 01 5E 00 00 25 1C 00 00 00 00 E0")
    assert codec.decode_curr_and_meas(one(data)) == ((350, 0), (9500, 0, 0))
    assert codec.reply_int16(codec.CMD_GET_CURR_AND_MEAS, (350, 0, 9500, 0, 0), 1) == data


def test_get_inputs_reply() -> None:
    data = hx("3A 3A 01 06 83 25 1C 00 00 BA")
    assert codec.decode_inputs(one(data)) == (9500, 0)
    assert codec.reply_int16(codec.CMD_GET_INPUTS, (9500, 0), 1) == data


def test_store_params_legacy_ack_ok() -> None:
    data = hx("3A 3A 01 02 01 01")
    assert codec.legacy_ack(True, 1) == data
    assert codec.is_ack(one(data), codec.CMD_STORE_PARAMS) is True
    assert codec.is_ack(one(codec.legacy_ack(False, 1)), codec.CMD_STORE_PARAMS) is False


def test_7x_ack_echoes_the_command_and_is_accepted() -> None:
    f = one(codec.encode(codec.CMD_STORE_PARAMS, b"\x01", 1))
    assert codec.is_ack(f, codec.CMD_STORE_PARAMS) is True
    f = one(codec.encode(codec.CMD_STORE_PARAMS, b"\x00", 1))
    assert codec.is_ack(f, codec.CMD_STORE_PARAMS) is False


def test_data_reply_is_not_an_ack() -> None:
    assert codec.is_ack(one(hx("3A 3A 01 06 85 01 5E 00 00 DA")), codec.CMD_STORE_PARAMS) is None


def test_int16_is_signed_big_endian() -> None:
    data = codec.reply_int16(codec.CMD_GET_CURRENTS, (-2, 0x7FFF), 1)
    assert data[5:9] == b"\xff\xfe\x7f\xff"
    assert codec.decode_currents(one(data)) == (-2, 32767)


def test_device_side_clips_out_of_range_values_to_int16() -> None:
    data = codec.reply_int16(codec.CMD_GET_INPUTS, (40000, -40000), 1)
    assert codec.decode_inputs(one(data)) == (32767, -32768)


def test_set_inputs_outside_int16_is_refused_before_any_byte() -> None:
    with pytest.raises(ValueError):
        codec.set_inputs(40000, 0, 1)


@pytest.mark.parametrize(
    "decode",
    [codec.decode_activate, codec.decode_inputs, codec.decode_currents, codec.decode_curr_and_meas],
)
def test_reply_of_wrong_command_or_size_is_a_frame_error(decode) -> None:
    with pytest.raises(FrameError):
        decode(one(hx("3A 3A 01 08 84 25 1C 00 00 00 00 BD")))


# ------------------------------------------------------------------ decoder rules


def test_decoder_skips_garbage_before_the_header() -> None:
    dec = codec.FrameDecoder()
    frames = dec.feed(b"\x00\xffjunk:" + hx("3A 3A 01 02 84 84"))
    assert [f.to_bytes() for f in frames] == [hx("3A 3A 01 02 84 84")]
    assert dec.stats.skipped_bytes == 6  # the last ":" is tried as a header, then dropped


@pytest.mark.parametrize("length", [0, 1, 129, 255])
def test_decoder_drops_len_out_of_range_and_resyncs(length: int) -> None:
    dec = codec.FrameDecoder()
    good = hx("3A 3A 01 02 86 86")
    frames = dec.feed(bytes((0x3A, 0x3A, 1, length, 0x86, 0x86)) + good)
    assert [f.to_bytes() for f in frames] == [good]
    assert dec.stats.bad_length == 1


def test_decoder_counts_bad_checksum_and_returns_no_frame() -> None:
    dec = codec.FrameDecoder()
    assert dec.feed(hx("3A 3A 01 08 84 25 1C 00 00 00 00 BE")) == []
    assert dec.stats.bad_checksum == 1


def test_decoder_finds_a_good_frame_swallowed_by_a_truncated_one() -> None:
    dec = codec.FrameDecoder()
    truncated = hx("3A 3A 01 0C 86 01 5E")  # claims 12 bytes, only 3 came
    good = hx("3A 3A 01 08 84 25 1C 00 00 00 00 BD")
    frames = dec.feed(truncated + good + good)
    assert [f.to_bytes() for f in frames][-2:] == [good, good]


def test_decoder_accepts_a_frame_one_byte_at_a_time_and_needed_is_exact() -> None:
    dec = codec.FrameDecoder()
    data = hx("3A 3A 01 0C 86 01 5E 00 00 25 1C 00 00 00 00 E0")
    assert dec.needed() == 4
    assert dec.feed(data[:4]) == []
    assert dec.needed() == 12
    out = []
    for b in data[4:]:
        out += dec.feed(bytes((b,)))
    assert [f.to_bytes() for f in out] == [data]
    assert dec.needed() == 4


def test_device_side_decoder_reports_the_raw_info_query() -> None:
    dec = codec.FrameDecoder(device_side=True)
    items = dec.feed(b"?\r")
    items += dec.feed(b"\n" + hx("3A 3A 01 02 00 00"))
    assert isinstance(items[0], codec.InfoQuery)
    assert items[1] == codec.Frame(1, codec.CMD_PING, b"")


# ------------------------------------------------------------ parameter list (protocol-qb.md §4)


def _param_packet(limits=(0, 19000), res=(3, 3, 3), n_extra_menus=1) -> bytes:
    slots = [codec.encode_param_slot(2, (1,), "1 - ID:")]
    slots += [codec.encode_param_slot(0, (0,), f"{k} - x:") for k in range(2, 7)]
    slots.append(codec.encode_param_slot(2, res, "7 - Resolutions:"))
    slots += [codec.encode_param_slot(3, (0, 0, 0), f"{k} - y:") for k in range(8, 11)]
    slots.append(codec.encode_param_slot(5, limits, "11 - Pos. limits [inf, sup]:"))
    slots.append(codec.encode_param_slot(7, (0.5, 2.0), "12 - floats:"))
    slots.append(codec.encode_param_slot(3, (750,), "13 - Current limit:"))
    return codec.encode_param_list(slots, [b"menu"] * n_extra_menus, 1)


def test_param_list_slot_layout_matches_the_reference_offsets() -> None:
    packet = _param_packet(limits=(0, 16000))
    body = packet[4:]  # offsets count from the command byte
    assert body[0] == 0x0C and body[1] == 13
    slot11 = 2 + 50 * (11 - 1)
    assert body[slot11] == 5 and body[slot11 + 1] == 2  # int32, two values
    assert struct.unpack(">2i", body[slot11 + 2 : slot11 + 10]) == (0, 16000)
    assert len(body) == 2 + 50 * 13 + 150 + 1
    assert packet[3] == len(body) & 0xFF  # legacy: the true length cut to 8 bits


def test_param_list_parses_limits_resolutions_and_labels() -> None:
    params = codec.parse_param_list(_param_packet(limits=(0, 16000), res=(3, 2, 1)))
    assert params.position_limits == (0, 16000)
    assert params.resolutions == (3, 2, 1)
    assert params.values(12) == (0.5, 2.0)
    assert params.find("current limit").values == (750,)
    assert params.params[11].label == "11 - Pos. limits [inf, sup]:"


def test_param_list_with_a_bad_checksum_is_a_frame_error() -> None:
    packet = bytearray(_param_packet())
    packet[600] ^= 0x10
    with pytest.raises(FrameError):
        codec.parse_param_list(bytes(packet))


def test_param_list_missing_parameter_11_is_a_frame_error() -> None:
    slots = [codec.encode_param_slot(2, (1,), "1 - ID:")]
    params = codec.parse_param_list(codec.encode_param_list(slots, [], 1))
    with pytest.raises(FrameError):
        _ = params.position_limits
