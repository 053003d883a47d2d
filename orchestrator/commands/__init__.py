"""One module per ``handshake`` sub-command."""

from __future__ import annotations

import argparse
import functools
import sys
from collections.abc import Callable

from orchestrator.exit_codes import ExitCode

Command = Callable[[argparse.Namespace], int]


def refuses_on_launch_error(command: Command) -> Command:
    """Wrap a command so a ``LaunchError`` (bad input, nothing moved) prints its message on
    stderr and leaves with its exit code instead of a traceback."""

    @functools.wraps(command)
    def wrapper(args: argparse.Namespace) -> int:
        from orchestrator.launch import LaunchError  # lazy: keeps `handshake --help` quick

        try:
            return command(args)
        except LaunchError as exc:
            print(exc, file=sys.stderr)
            return ExitCode(exc.exit_code)

    return wrapper
