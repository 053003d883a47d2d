"""The answer scale of a study's questionnaire, from the protocol copy each session keeps."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from orchestrator.analysis.errors import AnalysisInputError

DEFAULT_SCALE = 7  # the thesis's 1-7 items


def _scales(doc: Any) -> set[int]:
    """The scales a protocol's phases ask on: a phase's own ``scale``, else its kind's
    default when the kind asks a questionnaire (a user_study without ``scale`` asks 1-7)."""
    from orchestrator.registry import registry

    kinds = registry().phases
    out: set[int] = set()
    for phase in (doc or {}).get("phases", []) if isinstance(doc, dict) else []:
        if not isinstance(phase, dict):
            continue
        scale = phase.get("scale")
        if not isinstance(scale, int) or isinstance(scale, bool):
            kind = kinds.get(str(phase.get("kind")))
            if kind is None or not kind.roles.questionnaire:
                continue
            default = kind.defaults.get("scale")
            scale = default if isinstance(default, int) else DEFAULT_SCALE
        out.add(int(scale))
    return out


def scale_of(sessions: list) -> int:
    """The one scale the sessions' questionnaires ask on (1-7 when none says). Answers on two
    scales are refused (AnalysisInputError naming both and a session of each): a 4 of 5 and
    a 4 of 7 are not the same answer, so their means cannot be pooled."""
    first: dict[int, Path] = {}  # scale -> the first session asking on it
    for s in sessions:
        path = s.path / "protocol.yaml"
        try:
            doc = yaml.safe_load(path.read_text(encoding="utf-8")) if path.is_file() else None
        except (OSError, UnicodeDecodeError, yaml.YAMLError):
            continue
        for scale in sorted(_scales(doc)):
            first.setdefault(scale, s.path)
    if len(first) > 1:
        (a, at_a), (b, at_b) = sorted(first.items())[:2]
        raise AnalysisInputError(
            at_a / "protocol.yaml", None,
            f"answers on a 1-{a} scale here but on a 1-{b} scale in {at_b}; means on "
            "different scales cannot be pooled: analyse the sessions of each scale in a call "
            "of their own")
    return next(iter(first), DEFAULT_SCALE)
