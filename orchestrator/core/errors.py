"""The error every command that starts a session may end with before any device moves, in a
module of its own so that any layer (the operator's prompts too) can raise it without
importing the launch path."""

from __future__ import annotations

from orchestrator.core.exit_codes import ExitCode


class LaunchError(Exception):
    """Bad input found before any device moved; ``exit_code`` says how to leave."""

    def __init__(self, message: str, exit_code: int = ExitCode.BAD_INPUT) -> None:
        super().__init__(message)
        self.exit_code = exit_code
