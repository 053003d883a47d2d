"""`handshake ports`: the classifier on ListPortInfo entries built by hand, and the command."""

from __future__ import annotations

import json

import pytest
from serial.tools.list_ports_common import ListPortInfo

from hardware import ports
from orchestrator.cli import main


def port(device: str, vid=None, pid=None, manufacturer=None, product=None, description="n/a"):
    info = ListPortInfo(device, skip_link_detection=True)
    info.vid, info.pid = vid, pid
    info.manufacturer, info.product, info.description = manufacturer, product, description
    info.serial_number = "A1B2C3" if vid else None
    return info


@pytest.mark.parametrize(
    ("info", "kind", "likely"),
    [
        (port("/dev/ttyUSB0", 0x0403, 0x6015, "QB Robotics", "SHR 1234 A1B2C3"), "softhand", True),
        (port("/dev/ttyUSB1", 0x0403, 0x6001, "FTDI", "FT232R USB UART"), "softhand", False),
        (port("/dev/ttyUSB2", None, None, "qb  robotics"), "softhand", True),
        (port("/dev/ttyACM0", 0x2341, 0x0043, "Arduino (www.arduino.cc)", "Uno"), "arduino", True),
        (port("/dev/ttyACM1", 0x2A03, 0x0043, "Arduino Srl"), "arduino", True),
        (port("/dev/ttyUSB3", 0x1A86, 0x7523, None, "USB2.0-Serial"), "arduino", True),
        (port("/dev/ttyUSB4", 0x0403, 0x6001, "FTDI", "Arduino Nano clone"), "arduino", False),
        (port("/dev/ttyS0"), "unknown", False),
        (port("/dev/ttyUSB5", 0x10C4, 0xEA60, "Silicon Labs"), "unknown", False),
    ],
    ids=[
        "qb", "bare-ftdi", "qb-no-vid", "uno", "arduino-org", "ch340", "ftdi-clone", "ttyS",
        "cp210x",
    ],  # fmt: skip
)
def test_classifier_marks_softhand_and_arduino(info, kind: str, likely: bool) -> None:
    guess = ports.classify(info)
    assert (guess.kind, guess.likely) == (kind, likely)
    assert guess.device == info.device and guess.reason


def test_json_form_writes_usb_ids_in_hex() -> None:
    data = ports.classify(port("/dev/ttyACM0", 0x2341, 0x43, "Arduino")).to_json()
    assert (data["vid"], data["pid"], data["kind"]) == ("2341", "0043", "arduino")
    assert json.loads(json.dumps(data)) == data


def test_ports_command_prints_json_of_every_port(capsys) -> None:
    assert main(["ports", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [p["device"] for p in listed] == [g.device for g in ports.scan()]
    assert all({"device", "kind", "likely", "reason"} <= set(p) for p in listed)


def test_ports_command_table_names_the_guess() -> None:
    from rich.console import Console

    from orchestrator.commands.ports import render

    console = Console(width=200, record=True)
    render([ports.classify(port("/dev/ttyUSB0", 0x0403, 0x6015, "QB Robotics"))], console)
    text = console.export_text()
    assert "/dev/ttyUSB0" in text and "likely SoftHand" in text and "0403:6015" in text
    render([], console)
    assert "no serial ports found" in console.export_text()
