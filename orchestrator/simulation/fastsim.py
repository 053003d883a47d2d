"""The fast path: a simulated participant's whole session without the byte-level devices.

Each trial runs its kind's own handler (``PhaseKind.handler``) and its kind's own simulated
operator (``PhaseKind.operate``), as a dry run does, through a fast context
(``orchestrator.simulation.fastctx``). Around them tick the same ``SimulatedParticipant``,
the same controllers and modes, the same delay line, safety envelope and sensor chain, and the
same motor plant and palm physics as ``SimWorld``, at the loop's rate -- but no emulated port,
driver, state machine or session writer. So a plug-in kind gets the fast path (and ``study
power``) for free. It yields the analysis's own ``Trial``, ``Response`` and ``Session``
objects, so ``orchestrator.analysis.report.analyse`` runs on it unchanged.

One shortcut, exact for what the handlers and the analysis see: while the hand is out between
handshakes and the controller waits open, the world is not stepped (nothing is felt, F_h = 0,
the command stays 0); the handler and the operator are still asked every tick.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache, partial
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from hardware.base import HandLimits
from hardware.fsr.model import THESIS_FORCE_MAP, FsrConversion, OriginCubic
from hardware.sim.fsr_physics import InverseFsrChain, TabulatedInverse
from hardware.sim.motor import MotorPlant
from hardware.sim.world import palm_contact
from orchestrator.analysis import readers
from orchestrator.analysis.dataset import Session, Trial
from orchestrator.api.kind import PhaseKind
from orchestrator.control.controllers import controller_from_spec
from orchestrator.control.delay import DelayLine
from orchestrator.control.force_map import ForceMap
from orchestrator.control.modes import Command, ControllerMode, OpenHand, TickInputs
from orchestrator.control.plugin_calls import Calls, PluginFault
from orchestrator.control.record import TickRecord
from orchestrator.control.safety import SafetyEnvelope, SafetyLimits
from orchestrator.control.sensor_chain import ChainReading, SensorChain
from orchestrator.protocol.schedule import TrialPlan, build_schedule
from orchestrator.run import plugin_faults
from orchestrator.simulation import guard
from orchestrator.simulation.fastctx import FastEvent, FastOperating, FastRunContext
from orchestrator.simulation.operator import SimulatedOperator, on_scale
from orchestrator.simulation.participant import ParticipantProfile, SimulatedParticipant

# the simulated operator's pacing, as in a dry run (orchestrator/simulation/operator.py)
_OPERATOR = SimulatedOperator(None)
START_PAUSE_S = _OPERATOR.start_pause_s
_OPEN = Command(0.0)  # what a tripped tick commands
_NOTHING = (0.0, 0.0, 0.0)
# a trial with no time limit of its own that has not ended after this long never will (its
# operator never presses the key that ends it): the run fails, as a stuck dry run would be
# stopped, instead of spinning
UNENDED_TRIAL_S = 3600.0


@dataclass(frozen=True)
class World:
    """The simulated world's constants (``SimWorld``'s defaults): the hand's true force map
    and how the fingers press the hand onto the palm."""

    force_map: OriginCubic = THESIS_FORCE_MAP
    palm_coupling: float = 0.1
    palm_preload_n: float = 0.5
    preload_ticks: float = 50.0
    saturation_gf: float = 1600.0


@dataclass
class ParticipantRun:
    """What one simulated participant's session gives the analysis."""

    participant: str
    profile: ParticipantProfile
    q0: int
    trials: list[Trial]
    responses: list[readers.Response]
    session: Session


@dataclass
class TrialRun:
    """One trial as the fast path ran it: its columns and how it ended."""

    columns: dict[str, np.ndarray]
    trigger: str | None  # the handler's (``"finish"``), or None when the run failed
    details: dict[str, Any]  # the handler's outcome (a study's handshake count, ...)


# The sensor chains and the tabulated inverses are pure once built, and every participant of a
# protocol uses the same ones: built once per process, not once per participant (each
# inverse tabulates 400,001 points).
_tabulated = lru_cache(maxsize=16)(TabulatedInverse)
_inverse_chain = lru_cache(maxsize=16)(InverseFsrChain)


_MEMO_MAX = 200_000  # readings kept per chain (tens of MB at most)


@lru_cache(maxsize=16)
def _chain_of(conv: FsrConversion, cubic: OriginCubic, threshold_n: float
              ) -> tuple[SensorChain, dict[tuple[int, int, int], ChainReading]]:
    """The forward chain and its memo of readings by ADC counts: the chain is pure, and the
    fast path meets the same few thousand count triples again and again."""
    return SensorChain(conv, cubic, contact_threshold_n=threshold_n), {}


def _quiet_out_of_contact(mode: Any) -> bool:
    """Whether ``mode`` commands 0 whenever there is no contact (so a gap can be skipped)."""
    return isinstance(mode, OpenHand) or (isinstance(mode, ControllerMode)
                                          and mode.waiting_q == 0.0)


def _column(values: list[Any]) -> np.ndarray:
    """An extra column as numbers (a text cell, e.g. an empty one, is NaN)."""
    try:
        return np.array(values, float)
    except (TypeError, ValueError):
        return np.array([v if isinstance(v, int | float) else math.nan for v in values], float)


class _Hooks(NamedTuple):
    """A trial handler's per-tick hooks as the loop calls them (through ``Calls`` for a
    plug-in kind); ``extra`` and ``operate`` are None when the kind has none."""

    on_tick: Callable[[TickRecord], str | None]
    extra: Callable[[TickRecord], tuple[Any, ...]] | None
    operate: Callable[[FastOperating, TickRecord], None] | None


class FastSession:
    """One participant on the fast path, for one protocol."""

    def __init__(self, protocol: Any, profile: ParticipantProfile, world: World = World(),  # noqa: B008
                 *, phases: set[str] | None = None,
                 force_controllers: set[str] | None = None,
                 repeats_cap: int | None = None, order_seed: int | None = None) -> None:
        """``phases``: the phase kinds to simulate (None: all); ``force_controllers``: the
        controllers of a study's conditions whose forces are needed (None: all; the others
        only answer); ``repeats_cap``: at most this many repetitions of each hold trial;
        ``order_seed``: the conditions' order seed, as ``dry-run --seed`` sets it (None: the
        protocol's, per participant)."""
        self.protocol = protocol
        self.profile = profile
        self.world = world
        self.rate_hz = float(protocol.rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.participant = SimulatedParticipant(profile, step_s=self.dt, alone=True)
        cal = protocol.calibration
        conv = FsrConversion(rm_ohm=cal.fsr.rm_ohm, noise_counts=cal.fsr.noise_counts)
        self.chain, self._readings = _chain_of(conv, OriginCubic(*cal.fsr.cubic),
                                               float(cal.contact_threshold_n))
        self.fsr = _inverse_chain(FsrConversion(), OriginCubic(*cal.fsr.cubic),
                                  saturation_gf=float(world.saturation_gf), tabulated=True)
        self.force_map = ForceMap(OriginCubic(*cal.force_map))
        s = protocol.safety
        self.limits = SafetyLimits(q_max=s.q_max, f_max_n=s.f_max_n,
                                   rate_limit_ticks_per_s=s.rate_limit_ticks_per_s,
                                   f_h_trip_n=s.f_h_trip_n, current_trip_ma=s.current_trip_ma,
                                   sensor_watchdog_s=s.sensor_watchdog_s)
        self.motor = MotorPlant(q_max=s.q_max)
        self.fr_of = _tabulated(world.force_map, float(s.q_max), 1.0)
        self.delay = DelayLine(protocol.delay_s)
        types = protocol.plugins.controllers
        self.controllers = {name: controller_from_spec(name, spec.mapping(), types)
                            for name, spec in protocol.controllers.items()}
        self.ctx = FastRunContext(protocol, self.force_map, self.delay, self.controllers,
                                  profile)
        self.phases = phases
        self.repeats_cap = repeats_cap
        self.order_seed = order_seed
        self.force_controllers = force_controllers
        self._calls: Calls | None = None
        self.t = 0.0
        self._per_tick = world.palm_preload_n / max(world.preload_ticks, 1e-9)
        # one record and one inputs object, filled in each tick (no allocation per tick)
        self._inp = TickInputs(0.0, None, _NOTHING, 0.0, 0.0, False, 0, 0)
        self._rec = TickRecord(self._inp, 0, None, None, 0.0)

    @property
    def q0(self) -> int | None:
        """The participant's q0 once calibrated (or set by a caller who knows it)."""
        return self.ctx.q0

    @q0.setter
    def q0(self, value: int | None) -> None:
        self.ctx.q0 = None if value is None else int(value)

    # -- one trial: the kind's handler, driven tick by tick -----------------------------------

    @property
    def calls(self) -> Calls:
        """The record of this participant's calls into plug-in code (made when first needed:
        a protocol of built-in kinds and controllers never needs one)."""
        if self._calls is None:
            self._calls = guard.calls_for(self.protocol)
            guard.watch(self._calls)
        return self._calls

    def _stepper(self, mode: Any) -> tuple[Callable[[TickInputs], Command], bool]:
        """``mode``'s step as the loop calls it, and whether it is plug-in code (then timed
        and checked, as the control loop does: ``Calls.step``)."""
        if guard.ours(mode):
            return mode.step, False
        return partial(self.calls.step, mode), True

    def run_trial(self, plan: TrialPlan, kind: PhaseKind, spec: Any) -> TrialRun:  # type: ignore[type-arg]
        """Run ``plan``'s trial with ``kind``'s handler from ``self.t`` until the handler ends
        it (or the run fails); ``self.t`` is then the trial's last tick. A plug-in kind's hooks
        are called through ``self.calls``: a raise or a refused return is a PluginFault."""
        ctx, p, delay, motor = self.ctx, self.participant, self.delay, self.motor
        env = SafetyEnvelope(self.limits, HandLimits(0, self.limits.q_max))
        if ctx.q0 is not None:
            env.set_participant(ctx.q0, self.force_map)
        ctx.envelope, ctx.t = env, self.t
        builtin = guard.ours(kind) and guard.ours(kind.handler)
        calls = None if builtin else self.calls
        cls = kind.handler
        handler = cls(ctx, plan, spec) if calls is None else calls.call(
            cls, "__init__", cls, ctx, plan, spec)
        mode = handler.start(self.t) if calls is None else calls.call(
            handler, "start", handler.start, self.t, check=plugin_faults.mode_check)
        ctx.next_mode = None  # the loop runs what start returns
        roles = kind.roles
        p.set_task(roles.behaviour, self.t, controller=handler.controller,
                   planned=roles.planned)
        ended: list[str] = []
        on_event = handler.on_event if calls is None else partial(
            calls.call, handler, "on_event", handler.on_event, check=guard.trigger_check)

        def press(event: FastEvent) -> None:
            if not ended:  # after a trigger the trial is over: later keys go elsewhere
                trigger = on_event(event, ctx.t)
                if trigger:
                    ended.append(trigger)

        op = FastOperating(handler, p, delay, self.dt, press,
                           jog_interval_s=_OPERATOR.jog_interval_s,
                           slider_interval_s=_OPERATOR.slider_interval_s)
        op.due = self.t + START_PAUSE_S
        operate = kind.operate if type(kind).operate is not PhaseKind.operate else None
        on_tick, extra = handler.on_tick, handler.extra if handler.extra_columns else None
        if calls is not None:
            on_tick = partial(calls.call, handler, "on_tick", on_tick, check=guard.trigger_check)
            extra = extra and partial(calls.call, handler, "extra", extra)
            operate = operate and partial(calls.call, handler, "operate", operate)
        cols = self._ticks(handler, mode, _Hooks(on_tick, extra, operate), op, env, ended)
        motor.set_reference(0, self.t)  # the loop opens the hand once the trial is over
        p.set_task("idle", self.t)
        return TrialRun(cols, ended[0] if ended else None, dict(handler.outcome.details))

    def _ticks(self, handler: Any, mode: Any, hooks: _Hooks, op: FastOperating,
               env: SafetyEnvelope, ended: list[str]) -> dict[str, np.ndarray]:
        """The closed loop, one tick at a time; the trial's columns."""
        ctx, p, motor, fsr, chain, delay = (self.ctx, self.participant, self.motor, self.fsr,
                                            self.chain, self.delay)
        inp, rec = self._inp, self._rec
        prof = self.profile
        q0_true = float(prof.q0)
        fr_of, c, preload, per_tick = self.fr_of, self.world.palm_coupling, \
            self.world.palm_preload_n, self._per_tick
        share1, share3 = prof.fsr1_share, prof.fsr3_share
        dt = self.dt
        on_tick, extra, operate = hooks
        step, plugin_step = self._stepper(mode)
        k0 = round(self.t / dt)
        ts: list[float] = []
        fh: list[float] = []
        contact: list[bool] = []
        qref: list[int] = []
        xs: list[tuple[Any, ...]] = []
        k = 0
        limit = handler.total_s
        k_max = int(((limit if limit is not None else 0.0) + UNENDED_TRIAL_S) / dt)
        q_cmd = 0
        in_contact = False
        inp.q_output = 0
        readings = self._readings
        last_palm, reading = 0.0, chain.evaluate(fsr.counts(0.0, share1, share3))
        while not ended and ctx.failed is None:
            if k >= k_max:
                ctx.fail(f"trial {handler.plan.index} ({handler.plan.kind}) did not end within "
                         f"{k_max * dt:.0f} simulated seconds")
                break
            k += 1
            t = (k0 + k) * dt
            if ctx.next_mode is not None:  # set_mode takes effect at the next tick
                mode, ctx.next_mode = ctx.next_mode, None
                step, plugin_step = self._stepper(mode)
            hand_in = p.hand_in(t)
            if not hand_in and q_cmd == 0 and not in_contact and _quiet_out_of_contact(mode):
                nxt = p.next_hand_in(t)
                if nxt is not None and nxt - t > 2 * dt:
                    # the hand is out and the robot open until the next handshake: every tick
                    # reads 0 and commands 0; the handler and the operator still see each one
                    inp.fsr_n, inp.F_h, inp.F_h_delayed, inp.contact = _NOTHING, 0.0, 0.0, False
                    rec.q_ref, rec.F_r = 0, None
                    last = t
                    for _ in range(min(int((nxt - t) / dt) - 1, k_max - k)):
                        last = t
                        inp.t = ctx.t = t
                        ts.append(t)
                        fh.append(0.0)
                        contact.append(False)
                        qref.append(0)
                        if extra is not None:
                            xs.append(extra(rec))
                        if operate is not None and t >= op.due:
                            op.now = t
                            operate(op, rec)
                        if not ended:
                            trigger = on_tick(rec)
                            if trigger:
                                ended.append(trigger)
                        if ended or ctx.failed is not None or ctx.next_mode is not None:
                            break
                        k += 1
                        t = (k0 + k) * dt
                    delay.push(last, 0.0)
                    p.rest(last)
                    if ended or ctx.failed is not None or ctx.next_mode is not None:
                        continue
                    hand_in = p.hand_in(t)
            q = motor.position(t)
            fr, press = palm_contact(q - q0_true, hand_in, fr_of, c, preload, per_tick)
            squeeze = p.step(t, fr, hand_in)
            F_palm = squeeze + press if hand_in else 0.0
            if F_palm != last_palm:  # the sensors are pure: a steady press reads the same
                counts = fsr.counts(F_palm, share1, share3)
                known = readings.get(counts)
                if known is None:
                    if len(readings) >= _MEMO_MAX:
                        readings.clear()
                    known = readings[counts] = chain.evaluate(counts)
                reading = known
                last_palm = F_palm
            delay.push(t, reading.F_h)
            in_contact = reading.contact
            inp.t = ctx.t = t
            inp.fsr_n, inp.F_h, inp.contact = reading.fsr_n, reading.F_h, in_contact
            inp.F_h_delayed = delay.value_at(t)
            inp.q_output = int(q)
            wanted = step(inp) if env.check(inp, 0.0) is None else _OPEN
            q_cmd = env.command(wanted, t)
            motor.set_reference(q_cmd, t)
            rec.q_ref, rec.F_r, rec.trip = q_cmd, wanted.F_r, env.tripped
            ts.append(t)
            fh.append(reading.F_h)
            contact.append(in_contact)
            qref.append(q_cmd)
            if extra is not None:
                xs.append(extra(rec))
            if env.tripped is not None:  # the hand opened: the run ends, as a dry run's does
                if plugin_step and wanted.fault is not None:  # names the plug-in and where
                    raise PluginFault(wanted.fault)
                ctx.fail(f"{env.tripped.source}: {env.tripped.reason}")
                break
            if operate is not None and t >= op.due:
                op.now = t
                operate(op, rec)
            if not ended:
                trigger = on_tick(rec)
                if trigger:
                    ended.append(trigger)
        self.t = ts[-1] if ts else self.t
        cols = {"t": np.array(ts), "F_h": np.array(fh), "contact": np.array(contact, bool),
                "q_ref": np.array(qref, float)}
        for i, name in enumerate(handler.extra_columns):
            cols[name] = _column([x[i] for x in xs])
        return cols

    def _trial(self, plan: TrialPlan, cols: dict[str, np.ndarray]) -> Trial:
        name = f"{plan.index:02d}-{plan.kind}" + (f"-{plan.controller}" if plan.controller else "")
        return Trial(Path("sim") / self.profile.participant_id / f"{name}.csv", readers.SESSION,
                     self.profile.participant_id, plan.kind, plan.controller or "", plan.index,
                     cols["F_h"], cols["contact"], self.rate_hz, t=cols["t"], q_ref=cols["q_ref"],
                     q0=float(self.q0) if self.q0 is not None else None, columns=cols)

    def _answers(self, plan: TrialPlan, spec: Any) -> readers.Response:
        """The questionnaire after ``plan``'s trial, as the simulated operator types it."""
        ids = [q.id for q in spec.questions]
        answers = on_scale(self.participant.likert(plan.controller), len(ids), int(spec.scale))
        return readers.Response(self.profile.participant_id, plan.index, plan.controller or "",
                                {q: float(a) for q, a in zip(ids, answers, strict=True)})

    # -- the session -----------------------------------------------------------------------

    def _skipped(self, plan: TrialPlan, kind: PhaseKind) -> bool:  # type: ignore[type-arg]
        """Whether ``plan``'s trial is left out: a kind not asked for (a q0 provider and a
        questionnaire kind never are), a hold trial past ``repeats_cap``, a condition whose
        forces are not needed (it only answers), or a kind whose trials need the raw board
        counts the fast path does not make (the FSR calibration)."""
        roles = kind.roles
        if self.phases is not None and plan.kind not in self.phases and not (
                roles.q0 == "provides" or roles.questionnaire):
            return True
        if roles.analysis == "fsr":
            return True
        if roles.analysis == "holds" and self.repeats_cap is not None and (
                plan.repetition > self.repeats_cap):
            return True
        return bool(roles.conditions and self.force_controllers is not None
                    and plan.controller not in self.force_controllers)

    def run(self) -> ParticipantRun:
        """Every trial of the protocol's schedule for this participant, in order, each by its
        kind's handler; a trial whose kind the analysis reads (an analysis role, or a report
        of its own) is kept, and a questionnaire kind's trial is followed by the answers."""
        pid = self.profile.participant_id
        schedule = build_schedule(self.protocol, pid, seed_override=self.order_seed)
        specs = {ph.name: ph for ph in self.protocol.phases}
        trials: list[Trial] = []
        responses: list[readers.Response] = []
        ctx = self.ctx
        for plan in schedule.trials:
            spec = specs[plan.phase_name]
            kind = self.protocol.kind_of(plan.phase_name)  # resolved when it was built
            self.t += START_PAUSE_S  # the operator starts each trial after a short pause
            if self._skipped(plan, kind):
                if kind.roles.questionnaire:
                    responses.append(self._answers(plan, spec))
                continue
            run = self.run_trial(plan, kind, spec)
            ctx.note("machine", "trial_ended", trial=plan.index, completed=run.trigger == "finish",
                     **run.details)
            if ctx.failed is not None:
                ctx.manifest.update(status="aborted", end_reason=ctx.failed)
                break
            if kind.roles.analysis is not None or type(kind).report is not PhaseKind.report:
                trials.append(self._trial(plan, run.columns))
            if kind.roles.questionnaire:
                responses.append(self._answers(plan, spec))
        ctx.manifest["q0"] = self.q0
        session = Session(Path("sim") / pid, ctx.manifest, ctx.journal)
        return ParticipantRun(pid, self.profile, self.q0 or 0, trials, responses, session)
