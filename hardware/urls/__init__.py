"""pyserial URL handlers (``protocol_<scheme>`` modules) for the emulated devices.

pyserial's ``serial_for_url`` looks a URL's scheme up as ``<package>.protocol_<scheme>`` in
every package named in ``serial.protocol_handler_packages`` and opens that module's ``Serial``
class. :func:`register` adds this package to that list, which makes ``qbsim://``,
``fsrsim://`` and ``fault://`` openable by the production drivers. Nothing happens on import:
whoever wants the emulated devices (the simulated rig, ``handshake emulate``, the real rig for
``fault://`` drills, tests) calls :func:`register` once.
"""

from __future__ import annotations

import serial

PACKAGE = __name__
SCHEMES = ("qbsim", "fsrsim", "fault")


def register() -> None:
    """Teach pyserial the ``qbsim://``, ``fsrsim://`` and ``fault://`` schemes (idempotent)."""
    if PACKAGE not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append(PACKAGE)


def unregister() -> None:
    """Forget the schemes again (tests that check what an unregistered URL does)."""
    while PACKAGE in serial.protocol_handler_packages:
        serial.protocol_handler_packages.remove(PACKAGE)


def registered() -> bool:
    """Whether pyserial can open the emulated schemes now."""
    return PACKAGE in serial.protocol_handler_packages
