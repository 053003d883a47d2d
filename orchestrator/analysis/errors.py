"""The one error analysis raises for bad input: it names the file and the line."""

from __future__ import annotations

import re
from pathlib import Path


class AnalysisInputError(ValueError):
    """A recording cannot be read; ``str()`` is ``file:line: message`` (exit code 2)."""

    def __init__(self, path: str | Path, line: int | None, message: str) -> None:
        self.path = Path(path)
        self.line = line
        self.detail = message
        where = f"{self.path}:{line}" if line is not None else f"{self.path}"
        super().__init__(f"{where}: {message}")

    def __reduce__(self):  # survive a worker process
        return (type(self), (self.path, self.line, self.detail))


#: how much of a bad cell or line a message quotes
SHOWN_CHARS = 40


def shown(text: str | bytes) -> str:
    """``text`` safe to print: undecodable bytes and control characters escaped (``repr``),
    cut to ``SHOWN_CHARS`` characters, so a binary file never reaches the terminal raw."""
    if isinstance(text, bytes):
        text = text.decode("utf-8", "backslashreplace")
    cut = text[:SHOWN_CHARS]
    return repr(cut) + ("..." if len(text) > SHOWN_CHARS else "")


def natural_key(text: str) -> tuple:
    """Sort key that puts participant 2 before 10 (numbers compare as numbers)."""
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p)
                 for p in re.split(r"(\d+)", str(text)) if p)
