"""The SoftHand emulator answers byte for byte as the legacy firmware does, and its motor
follows the reference at bounded speed while the current rises with the force on the hand."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.qb import codec
from hardware.qb.emulator import QbDeviceEmulator
from hardware.sim.motor import MotorPlant
from orchestrator.control.clock import VirtualClock


def hx(text: str) -> bytes:
    return bytes.fromhex(text)


def device(load=None, **kwargs) -> tuple[QbDeviceEmulator, VirtualClock, MotorPlant]:
    clock = VirtualClock()
    plant = MotorPlant(load=load)
    return QbDeviceEmulator(plant, clock, **kwargs), clock, plant


def measure(emu: QbDeviceEmulator) -> tuple[int, int]:
    """(q, current) through the wire."""
    reply = codec.FrameDecoder().feed(emu.feed(codec.get_curr_and_meas(emu.device_id)))
    currents, positions = codec.decode_curr_and_meas(reply[0])
    return positions[0], currents[0]


def test_ping_is_answered_with_the_legacy_reply() -> None:
    emu, _, _ = device()
    assert emu.feed(hx("3A 3A 01 02 00 00")) == hx("3A 3A 01 02 00 00")


def test_broadcast_id_is_answered_with_own_id() -> None:
    emu, _, _ = device(device_id=5)
    assert emu.feed(codec.ping(0)) == codec.ping(5)


@pytest.mark.parametrize(
    "request_bytes",
    [
        hx("3A 3A 01 02 84 85"),  # bad checksum
        hx("3A 3A 02 02 84 84"),  # another device's id
        hx("3A 3A 01 02 07 07"),  # unknown command (7 = "not used")
        hx("3A 3A 01 01 84"),  # LEN <= 1
        bytes((0x3A, 0x3A, 1, 129)) + bytes(129),  # LEN > 128
        hx("3A 3A 01 04 82 25 1C 8B"),  # set inputs with a short payload
    ],
    ids=["checksum", "other-id", "unknown", "len<=1", "len>128", "short-payload"],
)
def test_silence_on_bad_frames(request_bytes: bytes) -> None:
    emu, _, _ = device()
    assert emu.feed(request_bytes) == b""
    assert emu.feed(codec.ping(1)) == codec.ping(1)  # and it still listens afterwards


def test_frame_for_another_id_is_unloaded_whole() -> None:
    emu, _, _ = device()
    other = codec.set_inputs(0x3A3A, 0, 2)  # its payload looks like a header
    assert emu.feed(other + codec.ping(1)) == codec.ping(1)


def test_store_params_gets_the_legacy_ack() -> None:
    emu, _, _ = device()
    assert emu.feed(hx("3A 3A 01 02 03 03")) == hx("3A 3A 01 02 01 01")


@pytest.mark.parametrize(
    "request_bytes",
    [codec.activate(True, 1), codec.set_inputs(5000, 0, 1), codec.set_baudrate(3, 1),
     codec.set_position_limits(0, 15000, 1), codec.hand_calibrate(-1, -1, 1)],
    ids=["activate", "set_inputs", "set_baudrate", "set_param", "calibrate-stop"],
)  # fmt: skip
def test_no_reply_to_fire_and_forget_commands(request_bytes: bytes) -> None:
    emu, _, _ = device()
    assert emu.feed(request_bytes) == b""


def test_get_activate_echoes_the_stored_byte() -> None:
    emu, _, _ = device()
    assert emu.feed(codec.get_activate(1)) == hx("3A 3A 01 03 81 00 81")
    emu.feed(codec.activate(True, 1))
    assert emu.feed(codec.get_activate(1)) == hx("3A 3A 01 03 81 03 82")


def test_references_are_clamped_to_the_limits() -> None:
    emu, _, _ = device(q_limits=(100, 16000))
    emu.feed(codec.set_inputs(20000, -5, 1))
    assert emu.feed(codec.get_inputs(1)) == codec.reply_int16(codec.CMD_GET_INPUTS, (16000, 100))


def test_limits_set_by_parameter_apply_and_can_be_switched_off() -> None:
    emu, _, _ = device()
    emu.feed(codec.set_position_limits(0, 12000, 1))
    emu.feed(codec.set_inputs(15000, 0, 1))
    assert codec.decode_inputs(codec.FrameDecoder().feed(emu.feed(codec.get_inputs(1)))[0]) == (
        12000,
        0,
    )
    emu.feed(codec.set_param(codec.PARAM_POS_LIMIT_ENABLE, b"\x00", 1))
    emu.feed(codec.set_inputs(15000, 0, 1))
    assert emu.refs == [15000, 0]


def test_reference_is_followed_only_while_activated() -> None:
    emu, clock, _ = device()
    emu.feed(codec.set_inputs(10000, 0, 1))
    clock.advance(2.0)
    assert measure(emu)[0] == 0
    emu.feed(codec.activate(True, 1))
    emu.feed(codec.set_inputs(10000, 0, 1))
    clock.advance(2.0)
    assert measure(emu)[0] == 10000


def test_activation_copies_the_measured_position_into_the_reference() -> None:
    emu, clock, _ = device()
    emu.feed(codec.activate(True, 1))
    emu.feed(codec.set_inputs(8000, 0, 1))
    clock.advance(2.0)
    emu.feed(codec.activate(False, 1))
    emu.feed(codec.set_inputs(0, 0, 1))  # ignored by the motor while off
    clock.advance(1.0)
    emu.feed(codec.activate(True, 1))
    assert emu.refs[0] == 8000  # no jump back to 0 on switch-on
    clock.advance(1.0)
    assert measure(emu)[0] == 8000


def test_param_list_is_one_long_packet_with_the_wrapped_len() -> None:
    emu, _, _ = device(q_limits=(0, 16000))
    packet = emu.feed(codec.get_param_list(1))
    assert len(packet) > 255
    assert packet[3] == (len(packet) - 4) & 0xFF
    params = codec.parse_param_list(packet)
    assert params.position_limits == (0, 16000)
    assert params.resolutions == (3, 3, 3)
    assert params.find("current limit").values == (750,)


def test_get_info_is_raw_ascii_and_answers_the_question_mark_too() -> None:
    emu, _, _ = device()
    for query in (codec.get_info(0, 1), b"?\r\n"):
        text = emu.feed(query)
        assert not text.startswith(codec.HEADER)
        assert b"Firmware version: " in text and b"ID: 1" in text


def test_current_rises_with_the_force_on_the_hand() -> None:
    squeeze = {"n": 0.0}
    emu, clock, _ = device(load=lambda q, t: squeeze["n"])
    emu.feed(codec.activate(True, 1))
    clock.advance(0.5)
    idle = measure(emu)[1]
    squeeze["n"] = 30.0
    clock.advance(0.01)
    assert measure(emu)[1] == idle + round(30.0 * emu.physics.ma_per_newton)


def test_frames_split_across_writes_are_assembled() -> None:
    emu, _, _ = device()
    data = codec.get_curr_and_meas(1)
    assert emu.feed(data[:3]) == b""
    assert emu.feed(data[3:]).startswith(hx("3A 3A 01 0C 86"))


KNOWN = [0, 1, 3, 4, 5, 6, 9, 10, 13, 128, 129, 130, 131, 132, 133, 134, 136, 137, 139, 144, 146]


@st.composite
def wire_chunks(draw) -> bytes:
    """Random bytes, or a request with a known command, a random payload and a random id."""
    if draw(st.booleans()):
        return draw(st.binary(max_size=40))
    cmd = draw(st.sampled_from(KNOWN))
    payload = draw(st.binary(max_size=8))
    return codec.encode(cmd, payload, draw(st.sampled_from([0, 1, 2])))


@settings(max_examples=300, deadline=None)
@given(st.lists(wire_chunks(), max_size=12))
def test_any_bytes_leave_the_device_standing_and_it_only_ever_speaks_as_itself(chunks) -> None:
    emu, clock, _ = device()
    replies = 0
    for chunk in chunks:
        clock.advance(0.001)
        out = emu.feed(chunk)  # never raises
        frames = codec.FrameDecoder().feed(out)
        assert all(f.device_id == emu.device_id for f in frames)
        replies += len(frames)
    assert replies <= emu.stats.requests
    # still answering: as on the firmware, a torn frame may swallow up to 4 + 128 bytes of
    # what follows, so the host retries (the driver does the same)
    assert any(codec.ping(1) in emu.feed(codec.ping(1)) for _ in range(2 + 132 // 6))
