"""The exit codes of every ``handshake`` command, in one place (the README lists them).

Scripts around a study branch on these, so they never change meaning:
``BAD_INPUT`` means nothing moved and the input needs fixing, ``EMERGENCY`` means the operator
stopped the hand with ``x``, ``INTERRUPTED`` is the shell's code for Ctrl-C (128 + SIGINT).
"""

from __future__ import annotations

from enum import IntEnum


class ExitCode(IntEnum):
    """What a ``handshake`` command's exit status means."""

    OK = 0
    """Done: the run completed, the file validated, the report was written."""
    FAILED = 1
    """Failed: a device error, a safety trip or a bug stopped the work (the hand was opened)."""
    BAD_INPUT = 2
    """Bad input: a protocol, a participant id, an argument or a data file needs fixing."""
    EMERGENCY = 3
    """Emergency stop: the operator pressed ``x`` (the hand was opened at once)."""
    INTERRUPTED = 130
    """Interrupted: Ctrl-C or SIGTERM (the hand was opened, the session can be resumed)."""


def legend() -> str:
    """One line for ``--help``: ``0 ok, 1 failed, ...``."""
    return ", ".join(f"{int(c)} {c.name.lower().replace('_', ' ')}" for c in ExitCode)
