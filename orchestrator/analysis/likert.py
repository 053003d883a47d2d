"""The answer scale of a study's questionnaire, from the protocol copy each session keeps."""

from __future__ import annotations

import yaml

DEFAULT_SCALE = 7  # the thesis's 1-7 items


def scale_of(sessions: list) -> int:
    """The largest ``scale`` a session's protocol.yaml gives a phase, else 1-7."""
    found = []
    for s in sessions:
        path = s.path / "protocol.yaml"
        try:
            doc = yaml.safe_load(path.read_text(encoding="utf-8")) if path.is_file() else None
        except (OSError, UnicodeDecodeError, yaml.YAMLError):
            continue
        for phase in (doc or {}).get("phases", []) if isinstance(doc, dict) else []:
            if isinstance(phase, dict) and isinstance(phase.get("scale"), int):
                found.append(phase["scale"])
    return max(found) if found else DEFAULT_SCALE
