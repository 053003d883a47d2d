"""The in-process port URLs: NAME and options parsed once for qbsim://, fsrsim:// alike."""

import pytest
import serial
from serial.serialutil import SerialException

from hardware import urls
from hardware.urls.common import split_url


def test_split_url_gives_the_name_and_the_last_value_of_each_option():
    name, opts = split_url("qbsim://rig/?id=2&id=3&speed=", "qbsim", ("id", "speed"), "usage")
    assert name == "rig"
    assert opts == {"id": "3", "speed": ""}


def test_split_url_refuses_another_scheme_and_unknown_options_naming_the_usage():
    with pytest.raises(SerialException, match=r"^usage: not starting with qbsim://"):
        split_url("fsrsim://", "qbsim", ("id",), "usage")
    with pytest.raises(SerialException, match=r"^usage: unknown option\(s\) ratee, x in"):
        split_url("fsrsim://?x=1&ratee=2", "fsrsim", ("rate",), "usage")


@pytest.mark.parametrize("url", ["fsrsim://?ratee=100", "qbsim://?idd=1"])
def test_both_emulated_ports_refuse_a_misspelt_option(url):
    urls.register()
    with pytest.raises(SerialException, match="unknown option"):
        serial.serial_for_url(url)
