"""One module per ``handshake`` sub-command."""

from __future__ import annotations

import argparse
import functools
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING

from orchestrator.core.exit_codes import ExitCode

if TYPE_CHECKING:
    from orchestrator.protocol.registry import Registry

Command = Callable[[argparse.Namespace], int]


def loaded_registry() -> Registry:
    """The built-in and installed phase kinds and controller types, loaded once per process
    (a broken plug-in is refused here, in one line, before any protocol is read). A command
    takes it here and passes it down; the core never fetches it."""
    from orchestrator.protocol.registry import registry

    return registry()


def refuses_on_launch_error(command: Command) -> Command:
    """Wrap a command so a ``LaunchError`` (bad input, nothing moved) prints its message on
    stderr and leaves with its exit code instead of a traceback."""

    @functools.wraps(command)
    def wrapper(args: argparse.Namespace) -> int:
        from orchestrator.run.launch import LaunchError  # lazy: keeps `handshake --help` quick

        try:
            return command(args)
        except LaunchError as exc:
            print(exc, file=sys.stderr)
            return ExitCode(exc.exit_code)

    return wrapper
