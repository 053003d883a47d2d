"""The SoftHand emulator in both firmware modes, byte for byte, and the driver against both:
the 7.x ping carries the serial number, GET_INFO is framed, writes are ACKed; the driver
accepts either, records firmware and device type, and refuses a two-motor SoftHand 2."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from hardware.base import DeviceError, UnsupportedDeviceError
from hardware.qb import codec, firmware
from hardware.qb.driver import SoftHand
from hardware.qb.emulator import QbDeviceEmulator
from hardware.qb.wiretap import read_tap
from hardware.sim.motor import MotorPlant
from orchestrator.control.clock import MonotonicClock, VirtualClock
from tests.conftest import read_line_matching, stop_process

REPO = Path(__file__).resolve().parents[1]


def hx(text: str) -> bytes:
    return bytes.fromhex(text)


def device(fw: int, **kwargs) -> QbDeviceEmulator:
    return QbDeviceEmulator(MotorPlant(), VirtualClock(), firmware=fw, **kwargs)


def test_the_ping_is_empty_on_6x_and_carries_the_serial_number_on_7x():
    assert device(6).feed(hx("3A 3A 01 02 00 00")) == hx("3A 3A 01 02 00 00")
    # 60010001 = 0x0393AE11 ("0060010001": type 006, sub-type 001, a SoftHand)
    assert device(7).feed(hx("3A 3A 01 02 00 00")) == hx("3A 3A 01 06 00 03 93 AE 11 2F")
    assert device(7, serial_number=60200001).feed(codec.ping(1)) == (
        codec.reply(0, (60200001).to_bytes(4, "big"), 1))


def test_a_parameter_write_is_acked_on_7x_and_silent_on_6x():
    write = hx("3A 3A 01 0C 0C 00 0B 00 00 00 00 00 00 4A 38 75")  # limits [0, 19000]
    assert device(6).feed(write) == b""
    assert device(7).feed(write) == hx("3A 3A 01 03 0C 01 0D")  # cmd 12, data 1


def test_acks_echo_the_command_on_7x_and_hold_the_value_in_its_place_on_6x():
    assert device(6).feed(hx("3A 3A 01 02 03 03")) == hx("3A 3A 01 02 01 01")
    assert device(7).feed(hx("3A 3A 01 02 03 03")) == hx("3A 3A 01 03 03 01 02")


def test_get_info_is_raw_text_on_6x_and_a_frame_of_32_byte_units_on_7x():
    request = hx("3A 3A 01 04 06 00 00 06")
    raw = device(6).feed(request)
    assert raw.startswith(b"\r\nFirmware version: SoftHand-emulator v6.1.0-sim\r\n")
    framed = device(7).feed(request)
    assert framed[:3] == hx("3A 3A 01")
    units = framed[3]
    assert len(framed) == 4 + units * 32
    body = framed[4:]
    assert body[0] == codec.CMD_GET_INFO and codec.checksum(body[:-1]) == body[-1]
    text = body[1:-1].rstrip(b"\x00")
    assert text.startswith(b"\r\nFirmware version: SoftHand-emulator v7.2.8-sim\r\n")
    assert firmware.info_text(framed) == text.decode()
    assert firmware.info_text(raw) == raw.decode()
    with pytest.raises(ValueError, match="bad checksum"):
        firmware.info_text(framed[:-1] + bytes((framed[-1] ^ 1,)))


@pytest.mark.parametrize("fw,family,kind,digits", [(6, "6.x", None, None),
                                                   (7, "7.x", "006/001", "0060010001")])
def test_the_driver_takes_either_firmware_and_says_which(fw, family, kind, digits):
    hand = SoftHand(f"qbsim://?firmware={fw}", clock=MonotonicClock())
    hand.connect()
    try:
        assert hand.firmware == f"SoftHand-emulator v{fw}{'.1.0' if fw == 6 else '.2.8'}-sim"
        assert hand.details == {
            "firmware": hand.firmware, "firmware_family": family, "device_type": kind,
            "device": "SoftHand" if fw == 7 else "SoftHand (6.x firmware: no type in the ping)",
            "serial_number": digits}
        hand.set_parameter(codec.PARAM_CURRENT_LIMIT, struct.pack(">h", 700))  # ACK or silence
        assert hand.read_inputs() == (0, 0)  # the ACK did not answer the next question
        assert hand.timeouts == 0
        hand.activate()
        hand.set_reference(5000)
        assert hand.read_inputs() == (5000, 0)
        hand.open()
    finally:
        hand.close()


def test_the_driver_refuses_a_softhand_2_by_its_type_code():
    hand = SoftHand("qbsim://?firmware=7&serial=60200001", clock=MonotonicClock())
    with pytest.raises(UnsupportedDeviceError,
                       match=r"SoftHand 2 \(two motors\) is not supported yet by the one-motor "
                             r"driver `softhand` \(serial number 0060200001, type 006/020\).*"
                             r"drive it with the driver `softhand2`"):
        hand.connect()
    hand.close()


@pytest.mark.parametrize("number", ["-5", "4294967296"])
def test_a_serial_number_outside_the_pings_4_bytes_is_refused_before_serving(number):
    # before the check it served and died at the first ping; the timeout ends that emulator
    done = subprocess.run([sys.executable, "-m", "orchestrator", "emulate", "qb-hand",
                           "--firmware", "7", "--serial-number", number],
                          capture_output=True, text=True, timeout=60, cwd=REPO,
                          stdin=subprocess.DEVNULL, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert done.returncode == 2
    assert done.stdout == ""  # no device path: nothing was served
    assert done.stderr.splitlines()[-1] == (
        f"handshake emulate qb-hand: error: argument --serial-number: serial number {number} "
        "does not fit the ping's 4 bytes: give 0 .. 4294967295")


@pytest.mark.parametrize("number", [-5, 2**32, 99999999999])
def test_the_emulator_and_the_qbsim_url_refuse_a_serial_number_that_does_not_fit(number):
    with pytest.raises(ValueError, match="does not fit the ping's 4 bytes"):
        device(7, serial_number=number)
    hand = SoftHand(f"qbsim://?firmware=7&serial={number}", clock=MonotonicClock())
    with pytest.raises(DeviceError, match="does not fit the ping's 4 bytes"):
        hand.connect()
    hand.close()


def test_the_largest_serial_number_that_fits_is_pinged_back():
    assert device(7, serial_number=2**32 - 1).feed(codec.ping(1)) == (
        codec.reply(0, b"\xff\xff\xff\xff", 1))


def test_handshake_run_on_a_softhand_2_exits_2_and_never_drives_it(tmp_path):
    tap = tmp_path / "hand.tap"
    emu = subprocess.Popen([sys.executable, "-m", "orchestrator", "emulate", "qb-hand",
                            "--firmware", "7", "--serial-number", "60200001",
                            "--wiretap", str(tap)], stdout=subprocess.PIPE,
                           stderr=subprocess.DEVNULL, cwd=REPO,
                           env={**os.environ, "PYTHONPATH": str(REPO)})
    board = subprocess.Popen([sys.executable, "-m", "orchestrator", "emulate", "fsr-board"],
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, cwd=REPO,
                             env={**os.environ, "PYTHONPATH": str(REPO)})
    try:
        hand_port = read_line_matching(emu.stdout, r"/dev/pts/\d+", 10)
        board_port = read_line_matching(board.stdout, r"/dev/pts/\d+", 10)
        done = subprocess.run(
            [sys.executable, "-m", "orchestrator", "run", str(REPO / "protocols/step.yaml"),
             "--participant", "P01", "--hand", hand_port, "--sensors", board_port,
             "--sessions", str(tmp_path / "s"), "--force"],
            capture_output=True, text=True, timeout=60, cwd=REPO, stdin=subprocess.DEVNULL,
            env={**os.environ, "PYTHONPATH": str(REPO)})
    finally:
        stop_process(emu)
        stop_process(board)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    line = done.stderr.strip().splitlines()[-1]  # after the doctor's findings, if any (--force)
    assert line.startswith(f"not started: SoftHand on {hand_port}: SoftHand 2 (two "
                           "motors) is not supported yet by the one-motor driver `softhand`")
    assert "the driver `softhand2`" in line
    frames = [f for _, f in read_tap(tap)]
    assert frames[0] == codec.ping(1)  # it was asked what it is ...
    assert {f[4] for f in frames} == {codec.CMD_PING}  # ... and nothing else was sent
    assert not list((tmp_path / "s").glob("*/*"))  # no session was kept for a run not made
