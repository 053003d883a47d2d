"""Golden bytes for the replies qbrobotics' qbAPI v6.1.0 waits for: parameter writes and ACKs
in either shape (``acks``), the commands a SoftHand does not carry out (said in the log and
counted, answered as the firmware answers them), and GET_INFO by type."""

from __future__ import annotations

import struct

import pytest

from hardware.qb import codec
from hardware.qb.driver import SoftHand
from hardware.qb.emulator import QbDeviceEmulator
from hardware.sim.motor import MotorPlant
from orchestrator.control.clock import MonotonicClock, VirtualClock


def hx(text: str) -> bytes:
    return bytes.fromhex(text)


def device(**kwargs) -> QbDeviceEmulator:
    return QbDeviceEmulator(MotorPlant(), VirtualClock(), **kwargs)


SET_LIMITS_19000 = hx("3A 3A 01 0C 0C 00 0B 00 00 00 00 00 00 4A 38 75")
STORE = hx("3A 3A 01 02 03 03")
LEGACY_ACK_OK = hx("3A 3A 01 02 01 01")


@pytest.mark.parametrize("fw,acks,reply", [
    (6, "firmware", b""),  # the 6.x firmware applies the write and says nothing
    (6, "qbapi", LEGACY_ACK_OK),  # qbAPI's commGetParamList reads one reply, byte 0 must be 1
    (7, "firmware", hx("3A 3A 01 03 0C 01 0D")),  # 7.x: the command echoed, then 1
    (7, "qbapi", LEGACY_ACK_OK),
])  # fmt: skip
def test_a_parameter_write_is_applied_and_answered_in_the_chosen_shape(fw, acks, reply):
    emu = device(firmware=fw, acks=acks, q_limits=(0, 12000))
    assert emu.feed(SET_LIMITS_19000) == reply
    assert emu.q_limits == (0, 19000)


@pytest.mark.parametrize("fw,acks,reply", [
    (6, "firmware", LEGACY_ACK_OK),
    (6, "qbapi", LEGACY_ACK_OK),
    (7, "firmware", hx("3A 3A 01 03 03 01 02")),  # what qbrobotics' 7.x library checks
    (7, "qbapi", LEGACY_ACK_OK),  # what qbAPI's commStoreParams checks (byte 0 == 1)
])  # fmt: skip
def test_store_params_is_acked_in_the_chosen_shape(fw, acks, reply):
    assert device(firmware=fw, acks=acks).feed(STORE) == reply


def test_an_unknown_ack_style_is_refused_by_name():
    with pytest.raises(ValueError, match="acks must be one of firmware, qbapi, got 'qbAPI'"):
        device(acks="qbAPI")


def test_a_serial_number_on_firmware_6_is_refused():
    with pytest.raises(ValueError, match="a serial number needs firmware 7"):
        device(firmware=6, serial_number=60010001)


@pytest.mark.parametrize("url", ["qbsim://", "qbsim://?acks=qbapi", "qbsim://?firmware=7",
                                 "qbsim://?firmware=7&acks=qbapi"])
def test_the_driver_takes_a_parameter_write_answered_either_way(url):
    hand = SoftHand(url, clock=MonotonicClock())
    hand.connect()
    try:
        hand.set_parameter(codec.PARAM_CURRENT_LIMIT, struct.pack(">h", 700))
        assert hand._ser.emulator.current_limit_ma == 700  # type: ignore[union-attr]
        assert hand.read_inputs() == (0, 0)  # an ACK did not answer the next question
        assert hand.timeouts == 0
    finally:
        hand.close()


def test_the_bootloader_request_is_acked_as_the_firmware_does_and_logged():
    lines: list[str] = []
    emu = device(log=lines.append)
    assert emu.feed(hx("3A 3A 01 02 09 09")) == LEGACY_ACK_OK
    assert emu.feed(codec.ping(1)) == codec.ping(1)  # and it carries on
    assert emu.stats.refused == {"BOOTLOADER (9)": 1}
    assert len(lines) == 1 and lines[0].startswith("BOOTLOADER (9): ACKed as the firmware")


@pytest.mark.parametrize("request_bytes,what", [
    (hx("3A 3A 01 02 0B 0B"), "CALIBRATE (11)"),  # qbAPI commCalibrate
    (hx("3A 3A 01 02 8A 8A"), "GET_COUNTERS (138)"),  # qbAPI commGetCounters
    (hx("3A 3A 01 04 06 00 03 05"), "GET_INFO type 3"),  # an SD-card reading
    (hx("3A 3A 01 02 07 07"), "command 7"),  # "not used"
])  # fmt: skip
def test_a_command_the_softhand_does_not_carry_out_is_counted_and_logged_once(request_bytes,
                                                                             what):
    lines: list[str] = []
    emu = device(log=lines.append)
    assert emu.feed(request_bytes) == b""  # what the firmware sends: nothing
    assert emu.feed(request_bytes) == b""
    assert emu.stats.refused == {what: 2}
    assert len(lines) == 1 and lines[0].startswith(f"{what}: ")
    assert lines[0].endswith("not carried out (totals at exit)")
    assert emu.stats.summary() == f"{what} x2"


def test_get_info_type_1_gives_the_usage_statistics_not_the_full_text():
    emu = device(q_limits=(0, 19000))
    for _ in range(3):
        emu.feed(codec.get_curr_and_meas(1))  # the hand is open: position 0, no current
    usage = emu.feed(hx("3A 3A 01 04 06 00 01 07"))
    assert usage.startswith(b"\r\nUSAGE STATISTICS\r\n\r\nPositions histogram (ticks):\r\n"
                            b"Bin 1 [1-1900]: 3\r\nBin 2 [1901-3800]: 0\r\n")
    assert b"Current histogram (mA):\r\nThreshold 1 [0-187]: 3\r\n" in usage
    assert b"Firmware version" not in usage
    assert emu.feed(hx("3A 3A 01 04 06 00 00 06")).startswith(b"\r\nFirmware version: ")


def test_get_info_type_1_on_firmware_7_is_framed():
    emu = device(firmware=7)
    framed = emu.feed(codec.get_info(codec.INFO_USAGE, 1))
    assert framed[:4] == hx("3A 3A 01") + bytes((len(framed) // 32,))
    assert framed[5:25] == b"\r\nUSAGE STATISTICS\r\n"


@pytest.mark.parametrize("url,why", [
    ("qbsim://?serial=60010001", "a serial number needs firmware 7"),
    ("qbsim://?acks=legacy", "acks must be one of firmware, qbapi, got 'legacy'"),
])  # fmt: skip
def test_a_qbsim_url_with_settings_that_cannot_work_is_refused(url, why):
    from serial import SerialException

    from hardware.urls.protocol_qbsim import emulator_for

    with pytest.raises(SerialException, match=why):
        emulator_for(url)
