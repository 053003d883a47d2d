"""The exit codes of every ``handshake`` command, in one place (the README lists them).

Scripts around a study branch on these, so they never change meaning:
``BAD_INPUT`` means nothing moved and the input needs fixing, ``EMERGENCY`` means the operator
stopped the hand with ``x``, ``INTERRUPTED`` is the shell's code for Ctrl-C (128 + SIGINT).
Any other signal that stops a run exits with the shell's code for it, 128 + its number
(``orchestrator.operator.signals`` has the table); the common ones are named here.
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
    TERMINAL_LOST = 129
    """The terminal went away (SIGHUP, the keys or the display lost): the hand was opened."""
    INTERRUPTED = 130
    """Interrupted: Ctrl-C or SIGTERM (the hand was opened, the session can be resumed)."""
    QUIT = 131
    """Ctrl-\\ (SIGQUIT): the hand was opened, the session can be resumed."""
    USER_SIGNAL_1 = 138
    """SIGUSR1: the hand was opened, the session can be resumed."""
    USER_SIGNAL_2 = 140
    """SIGUSR2: the hand was opened, the session can be resumed."""
    CTRL_Z = 148
    """Ctrl-Z (SIGTSTP): a run never suspends with the hand closed; it stops as for ``x``."""

    @classmethod
    def _missing_(cls, value: object) -> ExitCode | None:
        """128 + n for any other signal n that ended a run (SIGALRM 142, SIGPWR 158, ...)."""
        if isinstance(value, int) and 128 < value <= 128 + 64:
            member = int.__new__(cls, value)
            member._name_ = f"SIGNAL_{value - 128}"
            member._value_ = value
            return member
        return None


def legend() -> str:
    """One line for ``--help``: ``0 ok, 1 failed, ...``."""
    return ", ".join(f"{int(c)} {c.name.lower().replace('_', ' ')}" for c in ExitCode)
