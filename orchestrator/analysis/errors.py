"""The one error analysis raises for bad input: it names the file and the line."""

from __future__ import annotations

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
