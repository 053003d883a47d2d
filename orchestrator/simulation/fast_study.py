"""A simulated study on the fast path: N participants of the population, one seed, and the
same analysis ``handshake analyze`` runs on recorded sessions."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from orchestrator.analysis import report
from orchestrator.analysis.dataset import Dataset
from orchestrator.simulation import population as _population
from orchestrator.simulation.fastsim import FastSession, ParticipantRun, World


@dataclass(frozen=True)
class StudyDesign:
    """Who does what: ``open_loop_participants`` of the participants (the first ones) do the
    step and pseudorandom trials (the thesis had 8 of 15); every participant does the rest.
    ``phases``/``force_controllers`` narrow what is simulated (see ``FastSession``)."""

    participants: int = 15
    open_loop_participants: int = 8
    phases: frozenset[str] | None = None
    force_controllers: frozenset[str] | None = None
    open_loop_repeats: int | None = None  # at most this many of each (None: the protocol's)


def participant_ids(n: int) -> list[str]:
    """P01, P02, ... (numbered, so stratified draws spread over them)."""
    return [f"P{i:02d}" for i in range(1, n + 1)]


def simulate(protocol: Any, design: StudyDesign, seed: int,
             population: Mapping[str, Any] | None = None,
             world: World = World(),  # noqa: B008
             draws: str = "stratified") -> list[ParticipantRun]:
    """Every participant's fast-path session for one study seed; ``draws`` as in
    ``population.draw`` (power needs "independent": a real recruitment's variance)."""
    runs = []
    open_loop = set(protocol.plugins.kinds("holds"))  # the step and pseudorandom trials
    for i, pid in enumerate(participant_ids(design.participants)):
        phases = set(design.phases) if design.phases is not None else None
        if i >= design.open_loop_participants:
            every = {ph.kind for ph in protocol.phases}
            phases = (phases if phases is not None else every) - open_loop
        profile = _population.draw(pid, seed, population, draws)
        fc = set(design.force_controllers) if design.force_controllers is not None else None
        runs.append(FastSession(protocol, profile, world, phases=phases,
                                force_controllers=fc,
                                repeats_cap=design.open_loop_repeats).run())
    return runs


def dataset(runs: list[ParticipantRun]) -> Dataset:
    """The runs as the analysis's Dataset."""
    return Dataset("session", [t for r in runs for t in r.trials], [r.session for r in runs],
                   [x for r in runs for x in r.responses])


def analyse(runs: list[ParticipantRun], compare: list[tuple[str, str]] | None = None
            ) -> report.Results:
    """``handshake analyze``'s analysis of the simulated study."""
    return report.analyse(dataset(runs), compare=compare)
