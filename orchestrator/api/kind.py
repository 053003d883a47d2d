"""The interface of an experiment kind: one subclass of :class:`PhaseKind` holds all of it.

A kind says what its YAML looks like (a spec dataclass whose fields declare their parameters,
orchestrator/api/params.py, and checks that involve several fields), how it expands into
trials (the frozen schedule), which handler runs its trials, what it provides (its
:class:`~orchestrator.api.roles.Roles`), what the simulated operator does in it, and what the
analysis reports about it. The six thesis experiments are the first users; other packages add
kinds through the ``handshake.phases`` entry points (docs/plugins.md walks through one).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import ClassVar, Generic, TypeVar

from jsonschema import Draft202012Validator, validators

from hardware.base import DEVICE_Q_MAX
from orchestrator.api.context import Cell, OperateContext, Trial
from orchestrator.api.handler import TrialHandler
from orchestrator.api.params import (
    JSON,
    Declared,
    Schema,
    build_spec,
    declared,
    defaults_of,
    is_declared,
    schema_of,
)
from orchestrator.api.roles import AnalysisRole, Behaviour, Roles
from orchestrator.control.record import TickRecord
from orchestrator.spec.fragments import NAME, is_integer, is_number, obj
from orchestrator.spec.participant_info import InfoField
from orchestrator.spec.problems import Problem
from orchestrator.spec.yamldoc import Doc, Path_, label

# The version of this interface. A plug-in that needs a newer one sets ``requires_api``; the
# registry refuses it, naming its package, rather than failing mid-run.
API_VERSION = "1.0"

S = TypeVar("S")
H = TypeVar("H", bound=TrialHandler)  # type: ignore[type-arg]  # any spec's handler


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
    """What a kind's checks see: the document (for file:line:col), the whole data, the
    protocol's effective limits (written or default) and the controllers it defines."""

    doc: Doc
    data: Mapping[str, JSON]
    q_max: float
    f_max_n: float | None
    controllers: set[str]
    problems: list[Problem]
    f_h_trip_n: float | None = None
    rate_limit_ticks_per_s: float | None = None
    sensor_channels: int | None = None
    q0_by_hand_size: Mapping[int, int] = dataclasses.field(default_factory=dict)

    def add(self, path: Path_, message: str, *, key: bool = False) -> None:
        """Report a problem at ``path`` (at its key with ``key=True``)."""
        self.problems.append(self.doc.problem(path, message, key=key))

    def num(self, d: JSON, key: str, default: float | None = None) -> float | None:
        """``d[key]`` if a finite number, ``default`` if absent, None if mistyped (the schema
        reports that)."""
        if not isinstance(d, Mapping) or key not in d:
            return default
        v = d[key]
        return v if is_number(None, v) and isinstance(v, int | float) else None

    def tick(self, value: JSON, path: Path_) -> None:
        """A closure level must not exceed ``safety.q_max``."""
        # above the device's limit the schema reports it; below it, the protocol's ceiling
        if isinstance(value, int) and is_integer(None, value) and (
                0 <= value <= DEVICE_Q_MAX and value > self.q_max):
            self.add(path, f"{label(path)} is {value}, above safety.q_max; allowed: 0 to "
                     f"{int(self.q_max)}")

    def controller(self, ref: JSON, path: Path_) -> None:
        """A controller name must be defined under ``controllers:``."""
        if isinstance(ref, str) and ref not in self.controllers:
            self.add(path, f"{label(path)} names the controller '{ref}', which is not defined; "
                     f"allowed: {', '.join(sorted(self.controllers)) or 'none defined'}")


@dataclass
class PhaseCheck:
    """One phase as its kind's ``check_spec`` sees it: where its keys are (``at``), how to
    report (``add``), and the protocol's effective limits."""

    ctx: CheckContext
    path: Path_
    written: frozenset[str]

    def at(self, key: str, *sub: str | int) -> Path_:
        """The position of ``key`` (and below) if the YAML writes it, else of the phase."""
        return (*self.path, key, *sub) if key in self.written else self.path

    def add(self, where: str | Path_, message: str) -> None:
        """Report ``message`` at a key of the phase (see ``at``) or at a full path."""
        self.ctx.add(self.at(where) if isinstance(where, str) else where, message)

    @property
    def label(self) -> str:
        """The phase as messages name it, e.g. ``phases[2]``."""
        return label(self.path)

    @property
    def q_max(self) -> float:
        return self.ctx.q_max

    @property
    def f_h_trip_n(self) -> float | None:
        return self.ctx.f_h_trip_n

    @property
    def controllers(self) -> set[str]:
        return self.ctx.controllers

    @property
    def sensor_channels(self) -> int | None:
        return self.ctx.sensor_channels

    def check_reach_q0(self, within_s: float, key: str) -> None:
        """The hand, closing from 0 at ``safety.rate_limit_ticks_per_s``, must reach even the
        smallest q0 of the protocol's hand-size table within ``within_s`` (a trial's time
        limit): else no trial of the phase ever meets the participant's hand."""
        rate, table = self.ctx.rate_limit_ticks_per_s, self.ctx.q0_by_hand_size
        if rate is None or rate <= 0 or not table:
            return
        q0 = min(table.values())
        if q0 / rate > within_s:
            self.add(key, f"{self.label}: at safety.rate_limit_ticks_per_s {rate:g} the hand "
                     f"needs {q0 / rate:.1f} s to close to q0 {q0} (the smallest of "
                     f"calibration.q0_by_hand_size), longer than its {key} of {within_s:g} s; "
                     f"allowed: a rate limit of at least {q0 / within_s:.0f} ticks/s")

    def check_holds(self, levels: Sequence[int], hold_s: float, key: str = "hold_s") -> None:
        """Each level, held in turn from a rest at 0, must be reachable within its hold at
        ``safety.rate_limit_ticks_per_s``; the first that is not is reported at ``key``."""
        rate = self.ctx.rate_limit_ticks_per_s
        if rate is None or rate <= 0:
            return  # the schema reports it
        before = 0
        for level in levels:
            ramp_s = abs(level - before) / rate
            if ramp_s > hold_s:
                need = abs(level - before) / hold_s
                self.add(key, f"{self.label}: level {level} cannot be reached within its "
                         f"{hold_s:g} s hold: at safety.rate_limit_ticks_per_s {rate:g} the "
                         f"ramp from {before} takes {ramp_s:.1f} s; allowed: a rate limit of at "
                         f"least {need:.0f} ticks/s, or {key} of at least {ramp_s:.1f} s")
                return
            before = level


@dataclass(frozen=True)
class ReportSection:
    """A kind's part of the analysis report: a title, a few lines, and named tables (each a
    list of rows, a row a mapping of column to value)."""

    title: str
    lines: tuple[str, ...] = ()
    tables: Mapping[str, Sequence[Mapping[str, Cell | None]]] | None = None


_LEGACY_ROLES = ("questionnaire", "needs_q0", "provides_q0", "participant", "analysis_role")
_Validator = validators.extend(  # type: ignore[no-untyped-call]
    Draft202012Validator, type_checker=Draft202012Validator.TYPE_CHECKER.redefine_many(
        {"number": is_number, "integer": is_integer}))


class PhaseKind(Generic[S, H]):
    """Everything about one experiment kind. Subclass ``PhaseKind[MySpec, MyHandler]``, set
    the class attributes, override what the kind needs; register an instance through the
    ``handshake.phases`` entry point group (built-ins in ``orchestrator/protocol/registry.py``)."""

    name: ClassVar[str]  # the ``kind:`` in YAML
    title: ClassVar[str] = ""  # e.g. "step trial (4.2)"
    spec: type[S]  # a frozen dataclass, subclass of PhaseSpec, its fields declared with Param
    handler: type[H]
    roles: ClassVar[Roles] = Roles()
    # the thesis section whose experiment the kind reproduces ("4.2"); what compares a study
    # with the thesis's figures (population bands, synthetic sessions) finds its kinds so
    thesis_section: ClassVar[str | None] = None
    requires_api: ClassVar[str | None] = None  # the API version a plug-in needs, e.g. "1.0"
    defaults: ClassVar[Mapping[str, JSON]] = {}  # derived from the spec's declared fields
    # filled in by the registry: the distribution the kind comes from
    package: str = "handshake-orchestrator"
    version: str = ""

    def __init_subclass__(cls) -> None:
        super().__init_subclass__()
        legacy = {k: cls.__dict__[k] for k in _LEGACY_ROLES if k in cls.__dict__}
        if legacy and "roles" not in cls.__dict__:  # a kind written before Roles existed
            q0 = "provides" if legacy.get("provides_q0") else (
                "needs" if legacy.get("needs_q0") else cls.roles.q0)
            cls.roles = dataclasses.replace(
                cls.roles, q0=q0, questionnaire=bool(legacy.get("questionnaire",
                                                                cls.roles.questionnaire)),
                analysis=legacy.get("analysis_role", cls.roles.analysis),
                behaviour=legacy.get("participant", cls.roles.behaviour))
        spec = cls.__dict__.get("spec")
        if is_declared(spec) and "defaults" not in cls.__dict__:
            assert isinstance(spec, type)
            cls.defaults = defaults_of(spec)

    # -- what the kind provides (read-only views of ``roles``) -----------------------------
    @property
    def questionnaire(self) -> bool:
        """A questionnaire follows each trial."""
        return self.roles.questionnaire

    @property
    def needs_q0(self) -> bool:
        return self.roles.q0 == "needs"

    @property
    def provides_q0(self) -> bool:
        return self.roles.q0 == "provides"

    @property
    def participant(self) -> Behaviour:
        return self.roles.behaviour

    @property
    def analysis_role(self) -> AnalysisRole:
        return self.roles.analysis

    # -- the YAML --------------------------------------------------------------------------
    def declared(self) -> tuple[Declared, ...]:
        """The spec's declared parameters (empty for a kind that writes its schema itself)."""
        return declared(self.spec) if is_declared(self.spec) else ()

    def properties(self) -> Schema:
        """JSON Schema of the phase's own keys (``kind`` and ``name`` are added)."""
        return {d.name: schema_of(d) for d in self.declared()}

    def required(self) -> tuple[str, ...]:
        """Keys a phase of this kind must give."""
        return tuple(d.name for d in self.declared() if d.param.required)

    def check(self, ctx: CheckContext, ph: Mapping[str, JSON], path: Path_) -> None:
        """The checks of the declared parameters (closures against ``safety.q_max``,
        controllers defined, a key without default given), then ``check_spec`` with the
        built spec once the phase's own keys are valid."""
        complete = True
        for d in self.declared():
            if d.name not in ph:
                if not d.has_default and not d.param.required and d.param.absent is not None:
                    ctx.add(path, f"{label(path)} ({self.name}) has no {d.name}; allowed: "
                            f"{d.name}: {d.param.absent}")
                complete = complete and (d.has_default or dataclasses.is_dataclass(d.hint))
            value = ph.get(d.name, self.defaults.get(d.name))
            values = value if isinstance(value, list) else [value]
            for j, v in enumerate(values):
                at: Path_ = (*path, d.name, *((j,) if isinstance(value, list) else ()))
                if d.param.closure and d.name in ph:
                    ctx.tick(v, at)
                if d.param.controller:
                    ctx.controller(v, at if d.name in ph else (*path, "kind"))
            if d.param.closure and d.name not in ph:  # the default takes effect: check it too
                high = [v for v in values if isinstance(v, int) and v > ctx.q_max]
                if high:
                    ctx.add((*path, "kind"), f"{label(path)}: {d.name} is {value} by default, "
                            f"above safety.q_max {ctx.q_max:g}; allowed: 0 to {ctx.q_max:g} "
                            f"(write {d.name}: within it, or raise safety.q_max)")
        # (a kind without declared parameters writes its own check, or has none)
        if self.declared() and complete and self._valid(ph):
            spec = self.build(self.values(ph))
            self.check_spec(spec, PhaseCheck(ctx, path, frozenset(ph)))

    def check_spec(self, spec: S, at: PhaseCheck) -> None:
        """Checks that involve several fields, on the built, typed spec; report with
        ``at.add(key, message)``."""

    def _valid(self, ph: Mapping[str, JSON]) -> bool:
        schema = obj({"kind": {"const": self.name}, "name": NAME, **self.properties()},
                     self.title, ("kind", *self.required()))
        return bool(_Validator(schema).is_valid(dict(ph)))

    def values(self, ph: Mapping[str, JSON]) -> dict[str, JSON]:
        """The defaults merged with a phase's YAML, ``name`` defaulting to the kind."""
        v: dict[str, JSON] = {**self.defaults, **ph}
        v.setdefault("name", self.name)
        v.pop("kind", None)
        return v

    def build(self, values: Mapping[str, JSON]) -> S:
        """The typed spec from the defaults merged with the YAML (``name`` set, no ``kind``)."""
        names = {f.name for f in dataclasses.fields(self.spec)}  # type: ignore[arg-type]
        given = {k: v for k, v in values.items() if k in names and k != "kind"}
        if "kind" in names:
            given["kind"] = self.name
        if is_declared(self.spec):
            built = build_spec(self.spec, given)
            assert isinstance(built, self.spec)
            return built
        return self.spec(**given)

    def asks(self, spec: S) -> tuple[InfoField, ...]:
        """Participant information a phase needs before its session (asked at the terminal
        by ``run``, given with ``--info``, answered by the simulated participant in a dry
        run); a field the protocol's ``participant_info:`` defines is not added again."""
        return ()

    # -- the schedule -----------------------------------------------------------------------
    def plans(self, spec: S, ctx: PlanContext) -> list[PlanDraft]:
        """The trials of one phase; default one trial (a phase without repeats still writes
        a trial file)."""
        return [PlanDraft()]

    # -- the dry run -------------------------------------------------------------------------
    def operate(self, op: OperateContext[H], rec: TickRecord) -> None:
        """What the simulated operator does each tick while a trial runs (press keys with
        ``op.send``); default: nothing, the trial ends by itself."""

    # -- the analysis ------------------------------------------------------------------------
    def report(self, trials: Sequence[Trial]) -> list[ReportSection]:
        """Report sections about this kind's trials."""
        return []
