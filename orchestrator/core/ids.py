"""The participant-id rule: one pseudonym format, checked wherever an id comes in.

An id names a folder (``sessions/<id>/``) and seeds the schedule, so it must be a short,
safe path component that cannot be read as a command-line option: 1-32 letters, digits,
``_`` or ``-``, starting with a letter or a digit. No names, no spaces.
"""

from __future__ import annotations

import re

PARTICIPANT_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,31}")
"""The rule itself; use it with ``fullmatch`` (``match`` would accept a trailing newline)."""

PARTICIPANT_ID_RULE = "1-32 letters, digits, '_' or '-', starting with a letter or digit"
"""The rule in words, for the error message that refuses an id."""


def is_participant_id(text: str) -> bool:
    """Whether ``text`` is a valid pseudonymous participant id."""
    return PARTICIPANT_ID.fullmatch(text) is not None
