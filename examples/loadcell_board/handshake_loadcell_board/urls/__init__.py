"""The pyserial URL handler of the in-process emulator: ``loadcellsim://WORLD``.

pyserial's ``serial_for_url`` opens a URL's scheme as ``<package>.protocol_<scheme>.Serial``
for each package in ``serial.protocol_handler_packages``; :func:`register` adds this one
(the kind's ``Emulator.register``). Nothing happens on import.
"""

from __future__ import annotations

import serial

PACKAGE = __name__
SCHEME = "loadcellsim"


def register() -> None:
    """Teach pyserial the ``loadcellsim://`` scheme (idempotent)."""
    if PACKAGE not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append(PACKAGE)
