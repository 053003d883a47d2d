"""liblsl's own messages kept off the operator panel.

liblsl writes from C straight to file descriptor 2 (a stream going away, a network
interface it cannot use). On the panel's terminal those lines leave a stale header for the
rest of the run. So while the streams are open, descriptor 2 points at ``lsl.log`` in the
session folder, and Python's ``sys.stderr`` -- our own one-line messages, tracebacks -- at a
copy of the original descriptor, so they still reach the operator.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

LOG_NAME = "lsl.log"


@contextmanager
def liblsl_stderr_to(folder: Path) -> Iterator[Path]:
    """For the body: descriptor 2 appends to ``folder/lsl.log``; ``sys.stderr`` unchanged
    for the reader. Restored after, however the body ends."""
    path = Path(folder) / LOG_NAME
    try:
        sys.stderr.flush()
        original = os.dup(2)
    except (OSError, ValueError):  # no descriptor 2 at all: nothing to keep off the panel
        yield path
        return
    log = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o666)  # as open(): the umask
    saved_stderr = sys.stderr
    ours = open(original, "w", buffering=1, encoding="utf-8", errors="replace",  # noqa: SIM115
                closefd=False)
    try:
        os.dup2(log, 2)
        sys.stderr = ours
        yield path
    finally:
        ours.close()  # flushes; the descriptor stays open (closefd=False)
        sys.stderr = saved_stderr
        os.dup2(original, 2)
        os.close(original)
        os.close(log)
