"""Running and analysing sessions from a Python script: the functions behind
docs/scripting.md. A script uses these instead of the command line; they take the same paths
and names (a shipped protocol's name works as a protocol), write the same session folders, and
raise :class:`ScriptError` with the same one-line messages where a command would exit 2.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["Analysis", "RunResult", "ScriptError", "analyse", "dry_run", "shipped_protocols"]


class ScriptError(Exception):
    """Bad input to a scripted run or analysis; ``str()`` is the one line a command prints."""


@dataclass(frozen=True)
class RunResult:
    """How one run ended, and where its session folder is."""

    participant: str
    status: str  # "completed" or "aborted"
    reason: str
    exit_code: int  # what ``handshake dry-run`` would exit with
    session: Path

    @property
    def completed(self) -> bool:
        """Whether every trial ran to its end."""
        return self.status == "completed"


@dataclass(frozen=True)
class Analysis:
    """What ``handshake analyze`` computes: its tables by name (the CSV files it writes, as
    rows of column -> value) and its summary (``summary.json``)."""

    tables: Mapping[str, list[dict[str, Any]]]
    summary: Mapping[str, Any] = field(default_factory=dict)

    def table(self, name: str) -> list[dict[str, Any]]:
        """One table's rows; ScriptError naming the tables there are when it is absent."""
        if name not in self.tables:
            raise ScriptError(f"no table {name!r} in this analysis; there are: "
                              f"{', '.join(sorted(self.tables))}")
        return self.tables[name]


def shipped_protocols() -> list[str]:
    """The names of the protocols that ship with handshake (``handshake protocols``)."""
    from orchestrator import shipped

    return shipped.protocol_names()


def dry_run(protocol: str | Path, participant: str | None = None, *,
            sessions: str | Path = "sessions", seed: int | None = None) -> RunResult:
    """Run ``protocol`` (a file, or a shipped protocol's name) on the simulated rig on the
    virtual clock, as ``handshake dry-run`` does: the production drivers over emulated
    devices, a simulated participant (drawn from ``participant`` and ``seed``) and a
    simulated operator. ``participant`` defaults to the next free ``simNN``."""
    from orchestrator.core.errors import LaunchError
    from orchestrator.run.launch import prepare_new
    from orchestrator.run.rig import run_checklist
    from orchestrator.simulation.rig import SimRunOptions, build_sim_rig, clock_for, run_prepared

    root = Path(sessions)
    who = participant if participant is not None else next_simulated_id(root)
    clock = clock_for(False)
    try:
        prepared = prepare_new(protocol, who, root, clock, seed=seed, mode="dry-run")
    except LaunchError as exc:
        raise ScriptError(str(exc)) from None
    run_checklist(prepared.session, skip=True,
                  skip_reason="dry run from a script: confirmed by the simulated operator")
    options = SimRunOptions(quiet=True, sessions=root)
    rig = build_sim_rig(prepared, clock, seed=seed)
    try:
        outcome = run_prepared(prepared, rig, clock, options)
    except LaunchError as exc:
        raise ScriptError(str(exc)) from None
    return RunResult(who, outcome.status, outcome.reason, int(outcome.exit_code),
                     Path(outcome.session_path))


def analyse(paths: Sequence[str | Path], *, compare: Sequence[tuple[str, str]] = (),
            include_aborted: bool = False) -> Analysis:
    """Analyse session folders (or folders holding them) as ``handshake analyze`` does, with
    its default rules; ``compare`` adds force comparisons between controller pairs."""
    from orchestrator.analysis import dataset, report
    from orchestrator.analysis.errors import AnalysisInputError

    options = dataset.LoadOptions(include_aborted=include_aborted)
    try:
        data = dataset.load([Path(p) for p in paths], options=options)
        res = report.analyse(data, compare=list(compare))
    except AnalysisInputError as exc:
        raise ScriptError(str(exc)) from None
    return Analysis(dict(res.tables), dict(res.summary))


def next_simulated_id(sessions: Path) -> str:
    """sim01, sim02, ...: the first one with no folder under ``sessions`` yet, so repeated
    dry runs are new simulated people (``handshake dry-run`` without --participant too)."""
    k = 1
    while (Path(sessions) / f"sim{k:02d}").exists():
        k += 1
    return f"sim{k:02d}"
