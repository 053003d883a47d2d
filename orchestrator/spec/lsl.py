"""The ``lsl:`` block of a protocol (orchestrator/lab/ streams it): its JSON Schema fragment and
the settings it builds.

Pure data, no ``pylsl`` import: the protocol loader includes it whether or not the extra is
installed, and ``--lsl`` / ``--lsl-listen`` / ``--lsl-wait`` on the command line override it.

.. code-block:: yaml

    lsl:
      enabled: true                 # same as --lsl
      prefix: handshake             # streams handshake-sensors, handshake-hand, handshake-markers
      listen: [MoCapTriggers]       # same as --lsl-listen MoCapTriggers (repeatable)
      wait_for_consumers_s: 30      # before the first trial, wait for LabRecorder to connect
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

STREAM_NAME = {"type": "string", "pattern": "^[A-Za-z0-9_.-]{1,64}$"}

LSL_SCHEMA: dict[str, Any] = {
    "type": "object",
    "description": "Lab Streaming Layer: publish the run's streams and markers, record others'",
    "additionalProperties": False,
    "properties": {
        "enabled": {"type": "boolean", "default": False,
                    "description": "open the outlets on every run of this protocol (--lsl)"},
        "prefix": {**STREAM_NAME, "default": "handshake",
                   "description": "stream names: <prefix>-sensors, <prefix>-hand, "
                                  "<prefix>-markers"},
        "listen": {"type": "array", "items": STREAM_NAME, "uniqueItems": True, "default": [],
                   "description": "names of other marker streams written into journal.jsonl"},
        "wait_for_consumers_s": {"type": "number", "minimum": 0, "maximum": 600, "default": 0,
                                 "description": "before the run, wait up to this long for "
                                                "an inlet (LabRecorder) on every outlet"},
    },
}


@dataclass(frozen=True, slots=True)
class LslSettings:
    """What the protocol (then the command line) asks of LSL."""

    enabled: bool = False
    prefix: str = "handshake"
    listen: tuple[str, ...] = ()
    wait_for_consumers_s: float = 0.0

    @property
    def wanted(self) -> bool:
        """True when the run needs ``pylsl``: outlets or at least one listened stream."""
        return self.enabled or bool(self.listen)


def build_lsl(data: dict[str, Any] | None) -> LslSettings:
    """Settings from a validated protocol's ``lsl:`` mapping (absent -> LSL off)."""
    d = data or {}
    return LslSettings(
        enabled=bool(d.get("enabled", False)),
        prefix=str(d.get("prefix", "handshake")),
        listen=tuple(d.get("listen", ())),
        wait_for_consumers_s=float(d.get("wait_for_consumers_s", 0.0)),
    )


def with_command_line(base: LslSettings, *, lsl: bool = False, listen: list[str] | None = None,
                      wait_s: float | None = None) -> LslSettings:
    """The protocol's settings overridden by ``--lsl``, ``--lsl-listen`` and ``--lsl-wait``."""
    names = list(base.listen)
    for n in listen or ():
        if n not in names:
            names.append(n)
    return LslSettings(
        enabled=base.enabled or lsl,
        prefix=base.prefix,
        listen=tuple(names),
        wait_for_consumers_s=base.wait_for_consumers_s if wait_s is None else float(wait_s),
    )
