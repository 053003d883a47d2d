"""The interface of an experiment kind: one subclass of :class:`PhaseKind` holds all of it.

A kind says what its YAML looks like (defaults, a JSON Schema fragment, semantic checks), how
it expands into trials (the frozen schedule), where it sits in the state machine, which
handler runs its trials, what the simulated operator and participant do in it, and what the
analysis reports about it. The six thesis experiments are the first users; other packages add
kinds through the ``handshake.phases`` entry points (``orchestrator/registry.py``,
docs/plugins.md walks through one).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, ClassVar, Literal

from orchestrator.spec.fragments import DEVICE_Q_MAX, is_integer, is_number
from orchestrator.spec.yamldoc import Doc, Path_, label

if TYPE_CHECKING:
    from orchestrator.phases.base import TrialHandler
    from orchestrator.spec.problems import Problem

# What the simulated participant does while a trial of the kind runs.
Behaviour = Literal["idle", "still", "mirror", "handshakes", "palm", "aim"]
# How the analysis treats the kind's trial files: handshakes are segmented (user study),
# holds are step-like open-loop levels (transient filter, force-map fit).
AnalysisRole = Literal["handshakes", "holds", "delays", "q0", "fsr", None]


@dataclass(frozen=True, slots=True)
class PlanDraft:
    """One trial a kind asks for; the schedule numbers it and adds the phase's name."""

    controller: str | None = None
    levels: tuple[int, ...] = ()
    hold_s: float | None = None
    repetition: int = 1


@dataclass
class PlanContext:
    """What a kind may use to expand into trials: who, and the seed the caller forced."""

    participant_id: str
    seed_override: int | None
    participant_seed: Callable[[int, str], int]
    seeds: dict[str, int]  # a kind that draws per participant records its seed here
    controller_order: Sequence[str] | None = None  # a study's frozen order, when given


@dataclass
class CheckContext:
    """What a kind's semantic checks see: the document (for file:line:col), the whole data,
    the closure ceiling, the force ceiling and the controllers the protocol defines."""

    doc: Doc
    data: dict[str, Any]
    q_max: float
    f_max_n: float | None
    controllers: set[str]
    problems: list[Problem]

    def add(self, path: Path_, message: str, *, key: bool = False) -> None:
        """Report a problem at ``path`` (at its key with ``key=True``)."""
        self.problems.append(self.doc.problem(path, message, key=key))

    def num(self, d: Any, key: str, default: Any = None) -> Any:
        """``d[key]`` if a finite number, ``default`` if absent, None if mistyped (the schema
        reports that)."""
        if not isinstance(d, dict) or key not in d:
            return default
        v = d[key]
        return v if is_number(None, v) else None

    def tick(self, value: Any, path: Path_) -> None:
        """A closure level must not exceed ``safety.q_max``."""
        # above the device's limit the schema reports it; below it, the protocol's ceiling
        if is_integer(None, value) and 0 <= value <= DEVICE_Q_MAX and value > self.q_max:
            self.add(path, f"{label(path)} is {value}, above safety.q_max; allowed: 0 to "
                     f"{int(self.q_max)}")

    def controller(self, ref: Any, path: Path_) -> None:
        """A controller name must be defined under ``controllers:``."""
        if isinstance(ref, str) and ref not in self.controllers:
            self.add(path, f"{label(path)} names the controller '{ref}', which is not defined; "
                     f"allowed: {', '.join(sorted(self.controllers)) or 'none defined'}")


@dataclass(frozen=True)
class ReportSection:
    """A kind's part of the analysis report: a title, a few lines, and named tables."""

    title: str
    lines: tuple[str, ...] = ()
    tables: Mapping[str, list[dict[str, Any]]] | None = None


class PhaseKind:
    """Everything about one experiment kind. Subclass, set the class attributes, override what
    the kind needs; register an instance (built-ins in ``orchestrator/registry.py``, plug-ins
    through the ``handshake.phases`` entry point group)."""

    name: ClassVar[str]  # the ``kind:`` in YAML
    title: ClassVar[str] = ""  # e.g. "step trial (4.2)"
    spec: ClassVar[type]  # a frozen dataclass with ``name`` and ``kind`` fields
    defaults: ClassVar[Mapping[str, Any]] = {}
    handler: ClassVar[type[TrialHandler]]
    questionnaire: ClassVar[bool] = False  # a questionnaire follows each trial
    needs_q0: ClassVar[bool] = False  # refuses to start without the participant's q0
    provides_q0: ClassVar[bool] = False  # calibrates q0
    participant: ClassVar[Behaviour] = "idle"
    analysis_role: ClassVar[AnalysisRole] = None
    # the thesis section whose experiment the kind reproduces ("4.2"); what compares a study
    # with the thesis's figures (population bands, synthetic sessions) finds its kinds so
    thesis_section: ClassVar[str | None] = None
    # filled in by the registry: the distribution the kind comes from
    package: str = "handshake-orchestrator"
    version: str = ""

    # -- the YAML --------------------------------------------------------------------------
    def properties(self) -> dict[str, Any]:
        """JSON Schema of the phase's own keys (``kind`` and ``name`` are added)."""
        return {}

    def required(self) -> tuple[str, ...]:
        """Keys a phase of this kind must give."""
        return ()

    def check(self, ctx: CheckContext, ph: dict[str, Any], path: Path_) -> None:
        """Semantic checks a schema cannot express; report with ``ctx.add``."""

    def build(self, values: dict[str, Any]) -> Any:
        """The typed spec from the defaults merged with the YAML (``name`` set, no ``kind``)."""
        names = {f.name for f in fields(self.spec)} - {"kind"}
        return self.spec(**{k: v for k, v in values.items() if k in names})

    # -- the schedule and the machine -----------------------------------------------------
    def plans(self, spec: Any, ctx: PlanContext) -> list[PlanDraft]:
        """The trials of one phase; default one trial (a phase without repeats still writes
        a trial file)."""
        return [PlanDraft()]

    # -- the dry run -----------------------------------------------------------------------
    def operate(self, op: Any, orch: Any, rec: Any) -> None:
        """What the simulated operator does each tick while a trial runs (``op`` is the
        :class:`~orchestrator.simulation.operator.SimulatedOperator`; send keys with
        ``op.send``); default: nothing, the trial ends by itself."""

    def participant_task(self, orch: Any, plan: Any) -> dict[str, Any]:
        """Extra arguments for the simulated participant's task when a trial starts."""
        return {}

    # -- the analysis ----------------------------------------------------------------------
    def report(self, trials: Sequence[Any]) -> list[ReportSection]:
        """Report sections about this kind's trials (``analysis.dataset.Trial`` objects)."""
        return []
