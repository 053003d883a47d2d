"""The questionnaire phases of a protocol (their question ids and answer scale), from the
protocol copy each session keeps; analyses run per phase, each on its own scale."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from orchestrator.analysis.errors import AnalysisInputError
from orchestrator.analysis.readers import schedule_trials

if TYPE_CHECKING:
    from orchestrator.protocol.registry import Registry

DEFAULT_SCALE = 7  # the thesis's 1-7 items


@dataclass(frozen=True)
class PhaseQuestions:
    """One questionnaire phase: its name, question ids (in the protocol's order) and scale."""

    phase: str
    ids: tuple[str, ...]
    scale: int


def questionnaire_phases(doc: Any, reg: Registry | None = None) -> list[PhaseQuestions]:
    """The phases of a protocol document that ask a questionnaire, with their kind's defaults
    where the phase leaves ``questions`` or ``scale`` out (a user_study asks Q1..Q5 on 1-7)."""
    from orchestrator.protocol.registry import or_installed

    kinds = or_installed(reg).phases
    out: list[PhaseQuestions] = []
    for phase in (doc or {}).get("phases", []) if isinstance(doc, dict) else []:
        if not isinstance(phase, dict):
            continue
        kind = kinds.get(str(phase.get("kind")))
        if kind is not None and not kind.roles.questionnaire:
            continue
        scale: Any = phase.get("scale")
        if not isinstance(scale, int) or isinstance(scale, bool):
            if kind is None:  # a plug-in's kind not installed here: only what is written
                continue
            default = kind.defaults.get("scale")
            scale = default if isinstance(default, int) else DEFAULT_SCALE
        questions: Any = phase.get("questions")
        if not isinstance(questions, list):
            questions = kind.defaults.get("questions", []) if kind else []
        ids = tuple(str(q["id"]) for q in questions if isinstance(q, dict) and "id" in q)
        out.append(PhaseQuestions(str(phase.get("name") or phase.get("kind")), ids, int(scale)))
    return out


def session_phases(folder: Path, reg: Registry | None = None) -> list[PhaseQuestions]:
    """The questionnaire phases of the protocol a session ran (none when its copy is
    missing or unreadable: the answers' own header is then all there is)."""
    path = Path(folder) / "protocol.yaml"
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8")) if path.is_file() else None
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return []
    return questionnaire_phases(doc, reg)


def phase_of_trial(manifest: dict, phases: Iterable[PhaseQuestions]
                   ) -> dict[int, tuple[str, tuple[str, ...]]]:
    """trial number -> (phase, question ids), from the schedule a session's manifest keeps:
    how a legacy ``responses.csv`` row is read as it was written."""
    by_name = {p.phase: p.ids for p in phases}
    out: dict[int, tuple[str, tuple[str, ...]]] = {}
    for t in schedule_trials(manifest):
        if isinstance(t.get("index"), int) and t.get("phase") in by_name:
            out[t["index"]] = (str(t["phase"]), by_name[str(t["phase"])])
    return out


def scales_by_phase(sessions: list) -> dict[str, int]:
    """phase -> the scale its questions are answered on, over the sessions (1-7 when none
    says). Each phase is analysed on its own scale; one phase asked on two scales (two
    versions of a protocol pooled) is refused, naming both and a session of each: a 4 of 5
    and a 4 of 7 are not the same answer, so their means cannot be pooled."""
    first: dict[str, dict[int, Path]] = {}  # phase -> scale -> the first session asking on it
    for s in sessions:
        for p in session_phases(s.path):
            first.setdefault(p.phase, {}).setdefault(p.scale, s.path)
    for phase, scales in first.items():
        if len(scales) > 1:
            (a, at_a), (b, at_b) = sorted(scales.items())[:2]
            raise AnalysisInputError(
                at_a / "protocol.yaml", None,
                f"phase '{phase}' asks on a 1-{a} scale here but on a 1-{b} scale in {at_b}; "
                "means on different scales cannot be pooled: pick one version of the protocol "
                "(--protocol-sha)")
    return {phase: next(iter(scales)) for phase, scales in first.items()}
