"""The SoftHand 2 Motors' frames, byte for byte (golden bytes worked out by hand from the
frame rules of docs/protocol-qb.md: big-endian int16/int32, XOR of command and payload)."""

from __future__ import annotations

import pytest

from hardware.base import FrameError
from hardware.qb import codec, firmware, synergy
from hardware.qb import softhand2_codec as sh2


def frame(hexed: str) -> codec.Frame:
    (f,) = codec.FrameDecoder().feed(bytes.fromhex(hexed))
    assert isinstance(f, codec.Frame)
    return f


def test_set_inputs_carries_one_reference_per_motor():
    # 9500 = 25 1C, -3000 = F4 48; 82^25^1C^F4^48 = 07
    assert sh2.set_inputs(9500, -3000) == bytes.fromhex("3A3A0106 82 251C F448 07")
    assert sh2.set_inputs(0, 0) == bytes.fromhex("3A3A0106 82 0000 0000 82")


def test_get_measurements_reply_holds_four_encoders_two_per_motor():
    f = frame("3A3A010A 84 FB50 FB50 F448 F448 84")
    assert sh2.decode_measurements(f) == (-1200, -1200, -3000, -3000)
    assert sh2.motor_positions(sh2.decode_measurements(f)) == (-1200, -3000)


def test_a_three_value_measurement_reply_is_not_a_softhand_2s():
    with pytest.raises(FrameError, match="a SoftHand 2 sends 8"):
        sh2.decode_measurements(frame("3A3A0108 84 251C 0000 0000 BD"))


def test_get_currents_reply_holds_one_current_per_motor():
    # 120 = 00 78, -810 = FC D6
    assert sh2.decode_currents(frame("3A3A0106 85 0078 FCD6 D7")) == (120, -810)


def test_parameter_11_is_written_with_four_values_the_lower_one_negative():
    assert sh2.set_position_limits(-3000, 22000) == bytes.fromhex(
        "3A3A0114 0C 000B FFFFF448 000055F0 FFFFF448 000055F0 07")


def _params(values: tuple[int, ...]) -> codec.ParamList:
    slots = [codec.encode_param_slot(2, (1,), "1 - ID:")] + [
        codec.encode_param_slot(0, (0,), f"{k} - filler:") for k in range(2, 11)]
    slots.append(codec.encode_param_slot(5, values, "11 - Pos. limits [inf, sup]:"))
    return codec.parse_param_list(codec.encode_param_list(slots, []))


def test_parameter_11_with_four_values_is_read_from_the_list():
    params = _params((-3000, 22000, -3000, 22000))
    assert sh2.has_four_limits(params)
    assert sh2.position_limits(params) == (-3000, 22000)


@pytest.mark.parametrize(("values", "why"), [
    ((0, 19000), "holds 2 values"),
    ((-3000, 22000, -2000, 22000), "the motors' limits differ"),
    ((0, 22000, 0, 22000), "the lower one negative"),
])
def test_parameter_11_that_is_not_a_softhand_2s_is_refused(values, why):
    params = _params(values)
    with pytest.raises(FrameError, match=why):
        sh2.position_limits(params)


def test_the_synergy_commands_148_and_149():
    assert sh2.set_synergies(9500, 0) == bytes.fromhex("3A3A0106 94 251C 0000 AD")
    assert sh2.set_synergies(-3000, 0) == bytes.fromhex("3A3A0106 94 F448 0000 28")
    assert sh2.get_synergies() == bytes.fromhex("3A3A0102 95 95")
    assert sh2.decode_synergies(frame("3A3A0106 95 128E FF6A 9C")) == (4750, -150)


def test_the_4_byte_ping_serial_names_a_softhand_2():
    # 60200001 = 03 96 94 41, printed 0060200001: type 006, sub-type 020
    f = frame("3A3A0106 00 03969441 40")
    kind = firmware.device_type(f)
    assert (kind.digits, kind.code, kind.is_softhand2) == ("0060200001", ("006", "020"), True)
    assert kind.name == "SoftHand 2 (two motors)"
    assert not firmware.device_type(frame("3A3A0106 00 0393AE11 2F")).is_softhand2  # 006/001
    assert not firmware.device_type(frame("3A3A0102 00 00")).is_softhand2  # 6.x: no type


def test_the_7x_replies_a_host_accepts():
    assert codec.is_ack(frame("3A3A0103 0C 01 0D"), codec.CMD_GET_PARAM_LIST) is True
    assert codec.is_ack(frame("3A3A0103 0C 00 0C"), codec.CMD_GET_PARAM_LIST) is False
    assert codec.is_ack(frame("3A3A0102 01 01"), codec.CMD_STORE_PARAMS) is True  # legacy form


def test_multiplicative_synergies_put_the_closure_on_both_motors():
    inf, sup = -3000, 22000
    assert synergy.closure_span(inf, sup) == 19000
    assert synergy.motor_references(1.0, 0.0, inf, sup) == (9500, 9500)
    assert synergy.motor_references(0.0, 0.0, inf, sup) == (0, 0)
    # m = 1: motor 1 closes the hand, motor 2 holds at the lower limit
    assert synergy.motor_references(1.0, 1.0, inf, sup) == (22000, -3000)
    assert synergy.motor_references(0.0, 1.0, inf, sup) == (3000, -3000)
    assert synergy.motor_references(0.5, -0.5, inf, sup) == (875, 8625)


@pytest.mark.parametrize("m", [-1.0, -0.3, 0.0, 0.25, 1.0])
def test_the_sum_of_the_motor_references_is_the_closure_in_ticks(m):
    for q in (0, 1, 4750, 9001, 19000):
        q1, q2 = synergy.references_for_ticks(q, m, -3000, 22000)
        assert abs(synergy.closure_ticks(q1, q2) - q) <= 1
        assert -3000 <= q1 <= 22000 and -3000 <= q2 <= 22000


def test_a_direction_outside_minus_one_to_one_is_refused():
    with pytest.raises(ValueError, match=r"outside \[-1, 1\]"):
        synergy.check_direction(1.5)
