"""``guardian.json``: what the guardian did and when, in the session folder (docs/safety.md,
"The guardian").

The guardian process (:mod:`hardware.guardian`) writes it, atomically (temp file, fsync,
rename), only when it acts; ``handshake resume``, ``handshake analyze`` and the run's own
manifest read it with :func:`read_guardian_record`. Fields::

    acted           true
    cause           "main process died" | "heartbeat stopped"
    silence_ms      heartbeat silence when it acted (ms)
    opened_at_wall  ISO-8601 UTC time of the first open command
    opens_sent      open commands written so far
    main_pid        the run's process
    guardian_pid, timeout_s, port, earlier (the records of earlier runs of this session)

Standard library only: the guardian imports it.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

RECORD_NAME = "guardian.json"
CAUSE_DIED = "main process died"
CAUSE_SILENT = "heartbeat stopped"


def write_atomically(path: Path, data: Any) -> None:
    """Write ``data`` as JSON next to ``path``, fsync, rename over it: never half a file."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}-", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=2)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_guardian_record(session_dir: str | Path, record: dict[str, Any]) -> None:
    """Store ``record``; a record of an earlier run of the session is kept under ``earlier``."""
    path = Path(session_dir) / RECORD_NAME
    old = read_guardian_record(session_dir)
    if old is not None and old.get("guardian_pid") != record.get("guardian_pid"):
        earlier = list(old.pop("earlier", []))
        record = {**record, "earlier": [*earlier, old]}
    elif old is not None and "earlier" in old:
        record = {**record, "earlier": old["earlier"]}
    write_atomically(path, record)


def read_guardian_record(session_dir: str | Path) -> dict[str, Any] | None:
    """The guardian's record of ``session_dir``, or None when it never acted there (or the
    file is unreadable: a record is written whole or not at all, so that means none)."""
    try:
        data = json.loads((Path(session_dir) / RECORD_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("acted") is True else None
