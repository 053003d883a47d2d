"""Which sessions an analysis uses: by default only completed sessions of one protocol
(name and SHA-256), so that an aborted run or an edited protocol is never pooled silently."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Generic, Protocol, TypeVar

from orchestrator.analysis.errors import AnalysisInputError, natural_key


class SessionLike(Protocol):
    """What the choice reads of a dataset.Session (which imports this module)."""

    path: Path
    manifest: dict

    @property
    def participant(self) -> str: ...


Session = TypeVar("Session", bound=SessionLike)

COMPLETED = "completed"


@dataclass
class Choice(Generic[Session]):
    """The sessions used, the ones left out with the reason, and what widened the choice."""

    used: list[Session] = field(default_factory=list)
    skipped: list[tuple[Session, str]] = field(default_factory=list)
    widened: list[str] = field(default_factory=list)


def protocol_of(manifest: dict) -> tuple[str, str]:
    """(name, SHA-256) of the protocol a session ran; '' where the manifest lacks them."""
    return str(manifest.get("protocol_name") or ""), str(manifest.get("protocol_sha256") or "")


def label(protocol: tuple[str, str]) -> str:
    """``name (sha 1a2b3c4d)`` for tables and messages."""
    name, sha = protocol
    return f"{name or '?'} (sha {sha[:8]})" if sha else (name or "?")


def choose(sessions: list[Session], include_aborted: bool = False, allow_mixed: bool = False,
           protocol: str | None = None) -> Choice[Session]:
    """Apply the rules; raise AnalysisInputError when protocols mix and nothing says which."""
    out: Choice[Session] = Choice()
    if include_aborted:
        out.widened.append("--include-aborted: sessions that did not complete are included")
    if allow_mixed:
        out.widened.append("--allow-mixed-protocols: sessions of different protocols are pooled")
    candidates: list[Session] = []
    for s in sessions:
        status = str(s.manifest.get("status") or "unknown")
        if status != COMPLETED and not include_aborted:
            out.skipped.append((s, f"status {status!r}, not completed "
                                   "(--include-aborted takes it)"))
        elif protocol is not None and protocol_of(s.manifest)[0] != protocol:
            out.skipped.append((s, f"protocol {protocol_of(s.manifest)[0]!r}, "
                                   f"not --protocol {protocol!r}"))
        else:
            candidates.append(s)
    kinds: dict[tuple[str, str], list[Session]] = {}
    for s in candidates:
        kinds.setdefault(protocol_of(s.manifest), []).append(s)
    if len(kinds) > 1 and not allow_mixed:
        listing = "; ".join(f"{label(k)}: {len(v)} session(s), e.g. {v[0].path}"
                            for k, v in kinds.items())
        raise AnalysisInputError(
            candidates[0].path, None,
            f"sessions of {len(kinds)} protocols in one call ({listing}); analyse one "
            "protocol at a time (--protocol NAME), or pool them with --allow-mixed-protocols")
    out.used = sorted(candidates, key=lambda s: (natural_key(s.participant), str(s.path)))
    return out
