"""Seeded randomisation and the frozen trial schedule of a session (pure: no I/O).

The schedule is computed once, before trial 1, stored in the session manifest
(:meth:`Schedule.to_json`) and reloaded on resume (:meth:`Schedule.from_json`), so a resumed
session never re-draws anything.

Seeds:

- pseudorandom levels use the phase's own ``seed`` directly: the same order for everybody;
- the user-study order uses ``participant_seed(phase.seed or 0, participant)`` (thesis: three
  shuffled blocks seeded per participant), or the caller's ``seed_override`` (``--seed N``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from orchestrator.core.ids import PARTICIPANT_ID, PARTICIPANT_ID_RULE
from orchestrator.core.seeds import schedule_seed as participant_seed
from orchestrator.spec.draws import pseudorandom_levels, study_order  # noqa: F401 - re-exported

if TYPE_CHECKING:
    from orchestrator.protocol import Protocol


@dataclass(frozen=True, slots=True)
class TrialPlan:
    """One planned trial. ``index`` is 1-based across the whole protocol; ``hold_s`` is the
    time per level (step, pseudorandom), the run length (fsr_calibration), or None."""

    index: int
    phase_name: str
    kind: str
    controller: str | None
    levels: tuple[int, ...]
    hold_s: float | None
    repetition: int

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (keys as in docs/design.md's manifest ``schedule``)."""
        return {
            "index": self.index,
            "phase": self.phase_name,
            "kind": self.kind,
            "controller": self.controller,
            "levels": list(self.levels),
            "hold_s": self.hold_s,
            "repetition": self.repetition,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> TrialPlan:
        """The inverse of :meth:`to_json`."""
        hold = d.get("hold_s")
        return cls(
            index=int(d["index"]),
            phase_name=str(d["phase"]),
            kind=str(d["kind"]),
            controller=None if d.get("controller") is None else str(d["controller"]),
            levels=tuple(int(q) for q in d.get("levels") or ()),
            hold_s=None if hold is None else float(hold),
            repetition=int(d.get("repetition", 1)),
        )


@dataclass(frozen=True, slots=True)
class Schedule:
    """The frozen trials of one session. ``seed`` is the user-study order seed actually used
    (None without a user study); ``seeds`` gives it per user-study phase."""

    participant_id: str
    protocol_name: str
    seed: int | None
    seeds: dict[str, int]
    trials: tuple[TrialPlan, ...]

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict for the session manifest."""
        return {
            "participant": self.participant_id,
            "protocol_name": self.protocol_name,
            "seed": self.seed,
            "seeds": dict(self.seeds),
            "trials": [t.to_json() for t in self.trials],
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Schedule:
        """The inverse of :meth:`to_json` (also accepts a bare list of trials)."""
        if isinstance(d, list):
            d = {"trials": d}
        return cls(
            participant_id=str(d.get("participant", "")),
            protocol_name=str(d.get("protocol_name", "")),
            seed=None if d.get("seed") is None else int(d["seed"]),
            seeds={str(k): int(v) for k, v in (d.get("seeds") or {}).items()},
            trials=tuple(TrialPlan.from_json(t) for t in d["trials"]),
        )


def build_schedule(
    protocol: Protocol, participant_id: str, seed_override: int | None = None,
    controller_order: Sequence[str] | None = None,
) -> Schedule:
    """Freeze every trial of ``protocol`` for ``participant_id``: each phase's kind expands it
    into trials (``PhaseKind.plans``); a phase without repeats still gets one plan, since each
    trial writes a file. ``controller_order`` is a study's frozen, counterbalanced order."""
    from orchestrator.phases.kind import PlanContext  # lazy: the phases import this module
    from orchestrator.protocol.registry import guarded  # a plug-in's plans: one line naming it

    if not PARTICIPANT_ID.fullmatch(participant_id):
        raise ValueError(f"participant id {participant_id!r}: {PARTICIPANT_ID_RULE}")
    plans: list[TrialPlan] = []
    seeds: dict[str, int] = {}
    ctx = PlanContext(participant_id, seed_override, participant_seed, seeds, controller_order)
    for ph, kind in zip(protocol.phases, protocol.kinds, strict=True):  # resolved at build
        drafts = guarded(getattr(kind, "package", "unknown"),
                         f"phase kind '{ph.kind}': plans() of phase '{ph.name}'", kind.plans,
                         ph, ctx)
        for d in drafts:
            plans.append(TrialPlan(len(plans) + 1, ph.name, ph.kind, d.controller,
                                   tuple(int(q) for q in d.levels), d.hold_s, d.repetition))
    first = next(iter(seeds.values()), None)
    return Schedule(participant_id, protocol.name, first, seeds, tuple(plans))
