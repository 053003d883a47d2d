"""The rich Console the commands print their tables with.

On a terminal it is rich's own (the terminal's width). Printed to a file or a pipe, rich
would assume 80 columns and cut every table to fit, ``controll…`` for ``controller``; there
the width is left open (``COLUMNS`` still sets it when given), so a table is printed whole.
"""

from __future__ import annotations

import os
from typing import Any

#: columns for output that is no terminal: wide enough that no table is ever cut
UNCUT_WIDTH = 4096


def table_console(stderr: bool = False) -> Any:
    """A Console for tables on stdout (or stderr) that never truncates into a file or pipe."""
    from rich.console import Console

    console = Console(stderr=stderr)
    if console.is_terminal or os.environ.get("COLUMNS"):
        return console
    return Console(stderr=stderr, width=UNCUT_WIDTH)
