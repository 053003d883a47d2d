"""``handshake rig init``'s profile: the ports found (``hardware.ports``), named by their
``/dev/serial/by-id/`` links (stable across replugging and reboots, unlike ``/dev/ttyUSB0``),
with the shipped simulated rig's settings and the thesis's calibration until the rig's own
fits replace them (``handshake calibrate ... --rig``)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from hardware.ports import PortGuess

BY_ID = Path("/dev/serial/by-id")


def by_id_links(folder: Path | None = None) -> dict[str, str]:
    """Device path -> its by-id link (``/dev/ttyUSB0`` -> ``/dev/serial/by-id/usb-...``)."""
    folder = folder or BY_ID
    try:
        entries = sorted(folder.iterdir())
    except OSError:  # no by-id folder: no udev, or no USB serial device plugged in
        return {}
    return {os.path.realpath(e): str(e) for e in entries}


def pick(guesses: Sequence[PortGuess], kind: str) -> PortGuess | None:
    """The likeliest port of ``kind`` (a likely one before a maybe)."""
    found = [g for g in guesses if g.kind == kind]
    found.sort(key=lambda g: (not g.likely, g.device))
    return found[0] if found else None


def stable(device: str, links: dict[str, str]) -> str:
    return links.get(os.path.realpath(device), device)


def profile_text(name: str, hand: str, sensors: str, notes: Sequence[str]) -> str:
    """A rig profile for these ports: the simulated rig's text with the ports replaced."""
    from orchestrator.rigfile.locate import sim_rig

    text = sim_rig().path.read_text(encoding="utf-8")
    head = ["# The rig profile of this rig, written by `handshake rig init` (docs/rig.md).",
            "# The calibration below is the thesis's until `handshake calibrate fsr ... --rig "
            "FILE`", "# and `handshake calibrate force-map ... --rig FILE` write this rig's "
            "own fits.", *(f"# {n}" for n in notes), ""]
    body = text[text.index("\nname:") + 1:]
    body = body.replace("name: sim\n", f"name: {name}\n", 1)
    body = body.replace("description: Emulated SoftHand and FSR board (with the palm load "
                        "cell on channel 3).", "description: SoftHand and FSR board", 1)
    body = body.replace('port: "qbsim://rig"              # a real rig: '
                        "/dev/serial/by-id/usb-qbrobotics_...", f'port: "{hand}"', 1)
    body = body.replace('port: "fsrsim://rig"             # a real rig: '
                        "/dev/serial/by-id/usb-Arduino_...", f'port: "{sensors}"', 1)
    body = body.replace("# Bounds that may only tighten a protocol's safety: (a looser one is "
                        "refused). The\n# simulated rig adds none, so each protocol's own "
                        "bounds hold.", "# Bounds that may only tighten a protocol's safety: "
                        "(a looser one is refused),\n# e.g. f_max_n: 30 for a smaller hand.")
    return "\n".join(head) + body
