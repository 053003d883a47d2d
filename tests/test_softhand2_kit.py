"""The built-in softhand2 kind passes the device conformance kit (orchestrator.api.testing)
against its own emulator: lifecycle, open() from another thread, silence and a vanished port,
limits read from parameter 11's four values, fuzzed bytes."""

from __future__ import annotations

from orchestrator.api.testing import ServedLimits, check_hand
from orchestrator.devices import build_device_registry


def test_the_softhand2_kind_passes_the_conformance_kit():
    kind = build_device_registry(False).hand("softhand2")
    # direction 0, the rig's default: the kit's "the hand opens within 0.3 s" is the one-motor
    # hand's travel; with m != 0 one emulated motor travels further (at half the top speed)
    figures = check_hand(kind, {"direction": 0.0},
                         limits=ServedLimits(("--motor-limits=-2000,18000",), 0, 16000))
    assert figures
