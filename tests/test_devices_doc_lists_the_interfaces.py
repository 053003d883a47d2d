"""docs/devices.md "The interfaces" lists every field of the kinds and values a device
package builds and every member of the driver protocols, so a reader needs no code; and
docs/plugins.md no longer says the devices' interfaces are missing."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from orchestrator import api

ROOT = Path(__file__).resolve().parent.parent
DOC = (ROOT / "docs" / "devices.md").read_text()
SECTION = DOC[DOC.index("## The interfaces"):DOC.index("## The example")]


def _fields(cls: type) -> list[str]:
    if dataclasses.is_dataclass(cls):
        return [f.name for f in dataclasses.fields(cls)]
    return list(getattr(cls, "_fields", ()))


@pytest.mark.parametrize("cls", [api.SensorKind, api.HandKind, api.Emulator, api.GuardianOpen,
                                 api.SensorSample, api.ForceReading, api.BoardStats,
                                 api.HandState, api.HandLimits])
def test_every_field_of_a_kind_or_value_is_in_the_interfaces_section(cls: type) -> None:
    missing = [f for f in _fields(cls) if not re.search(rf"\b{f}\b", SECTION)]
    assert not missing, f"{cls.__name__}: {missing} not in docs/devices.md 'The interfaces'"


@pytest.mark.parametrize("proto", [api.Hand, api.ForceSensor])
def test_every_required_member_of_a_driver_is_in_the_interfaces_section(proto: type) -> None:
    members = [m for m in vars(proto) if not m.startswith("_")] + list(
        getattr(proto, "__annotations__", {}))
    missing = sorted({m for m in members if f"`{m}" not in SECTION})
    assert not missing, f"{proto.__name__}: {missing} not in docs/devices.md 'The interfaces'"


def test_the_docs_say_how_the_in_process_emulator_is_laid_out_and_what_the_kit_needs() -> None:
    for words in ("protocol_myscheme", "`Serial`", "serial.protocol_handler_packages",
                  "DeviceError(device, port, message)"):
        assert words in SECTION, words
    assert 'pip install "handshake-orchestrator[kit]"' in DOC
    assert "will join this module" not in (ROOT / "docs" / "plugins.md").read_text()
