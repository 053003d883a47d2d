"""The fast path: a simulated participant's whole session without the byte-level devices.

It steps the same ``SimulatedParticipant``, the same controllers (``ControllerMode``,
``HoldPosition``), the same delay line, safety envelope and sensor chain as a dry run, and the
same motor plant and palm physics as ``SimWorld``, at the loop's rate -- but no emulated port,
driver, state machine or session writer. It yields the analysis's own ``Trial``, ``Response``
and ``Session`` objects, so ``orchestrator.analysis.report.analyse`` runs on it unchanged.

Two shortcuts, both exact for the trial files the analysis reads: the q0 calibration is the
simulated operator's jog rule applied to the participant's hand (no trial is recorded), and
while the hand is out between handshakes the ticks are filled in at once (hand open, nothing
felt, F_h = 0) instead of being stepped one by one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hardware.base import HandLimits
from hardware.fsr.model import THESIS_FORCE_MAP, FsrConversion, OriginCubic
from hardware.sim.fsr_physics import InverseFsrChain, TabulatedInverse
from hardware.sim.motor import MotorPlant
from hardware.sim.world import palm_contact
from orchestrator.analysis import readers
from orchestrator.analysis.dataset import Session, Trial
from orchestrator.control.controllers import controller_from_spec
from orchestrator.control.delay import DelayLine
from orchestrator.control.force_map import ForceMap
from orchestrator.control.modes import Command, ControllerMode, HoldPosition, TickInputs
from orchestrator.control.safety import SafetyEnvelope, SafetyLimits
from orchestrator.control.sensor_chain import SensorChain
from orchestrator.schedule import TrialPlan, build_schedule
from orchestrator.simulation.participant import ParticipantProfile, SimulatedParticipant

# the simulated operator's pacing (orchestrator/simulation/operator.py defaults)
START_PAUSE_S = 0.5
SLIDER_INTERVAL_S = 0.5


def behaviour_of(plan: TrialPlan, protocol: Any) -> tuple[str, bool]:
    """What the participant is asked to do in ``plan``'s trial (the phase kind declares it),
    and whether the trial has a planned number of handshakes."""
    roles = protocol.kind_of(plan.phase_name).roles
    return roles.behaviour, roles.planned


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


def jog_q0(true_q0: float, coarse: int, fine: int, contact_ticks: float) -> int:
    """Where the simulated operator's manual q0 search stops: coarse steps until contact, one
    coarse step back, fine steps until contact (contact ``contact_ticks`` past the hand)."""
    q = 0
    while q - true_q0 < contact_ticks:
        q += coarse
    q -= coarse
    while q - true_q0 < contact_ticks:
        q += fine
    return q


class FastSession:
    """One participant on the fast path, for one protocol."""

    def __init__(self, protocol: Any, profile: ParticipantProfile, world: World = World(),  # noqa: B008
                 *, phases: set[str] | None = None,
                 force_controllers: set[str] | None = None,
                 repeats_cap: int | None = None, order_seed: int | None = None) -> None:
        """``phases``: the phase kinds to simulate (None: all); ``force_controllers``: the
        user-study controllers whose forces are needed (None: all; the others only answer);
        ``repeats_cap``: at most this many repetitions of each step/pseudorandom trial;
        ``order_seed``: the user-study order's seed, as ``dry-run --seed`` sets it (None: the
        protocol's, per participant)."""
        self.protocol = protocol
        self.profile = profile
        self.world = world
        self.rate_hz = float(protocol.rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.participant = SimulatedParticipant(profile, step_s=self.dt)
        cal = protocol.calibration
        conv = FsrConversion(rm_ohm=cal.fsr.rm_ohm, noise_counts=cal.fsr.noise_counts)
        self.chain = SensorChain(conv, OriginCubic(*cal.fsr.cubic),
                                 contact_threshold_n=cal.contact_threshold_n)
        self.fsr = InverseFsrChain(FsrConversion(), OriginCubic(*cal.fsr.cubic),
                                   saturation_gf=world.saturation_gf)
        self.force_map = ForceMap(OriginCubic(*cal.force_map))
        s = protocol.safety
        self.limits = SafetyLimits(q_max=s.q_max, f_max_n=s.f_max_n,
                                   rate_limit_ticks_per_s=s.rate_limit_ticks_per_s,
                                   f_h_trip_n=s.f_h_trip_n, current_trip_ma=s.current_trip_ma,
                                   sensor_watchdog_s=s.sensor_watchdog_s)
        self.motor = MotorPlant(q_max=s.q_max)
        self.fr_of = TabulatedInverse(world.force_map, float(s.q_max), 1.0)
        self.delay = DelayLine(protocol.delay_s)
        types = protocol.plugins.controllers
        self.controllers = {name: controller_from_spec(name, spec.mapping(), types)
                            for name, spec in protocol.controllers.items()}
        self.phases = phases
        self.repeats_cap = repeats_cap
        self.order_seed = order_seed
        self.force_controllers = force_controllers
        self.t = 0.0
        self.q0: int | None = None
        self._per_tick = world.palm_preload_n / max(world.preload_ticks, 1e-9)

    # -- the closed loop -------------------------------------------------------------------

    def _loop(self, envelope: SafetyEnvelope, mode_at: Callable[[float], Any],
              stop: Callable[[float, bool], bool], max_s: float | None,
              skip_gaps: bool) -> dict[str, np.ndarray]:
        """Tick from ``self.t`` until ``stop(t, contact)`` or ``max_s``; the trial's columns."""
        p, motor, fsr, chain, delay = self.participant, self.motor, self.fsr, self.chain, self.delay
        prof = self.profile
        q0_true = float(prof.q0)
        fr_of, c, preload, per_tick = self.fr_of, self.world.palm_coupling, \
            self.world.palm_preload_n, self._per_tick
        share1, share3 = prof.fsr1_share, prof.fsr3_share
        dt = self.dt
        k0 = round(self.t / dt)
        ts: list[float] = []
        fh: list[float] = []
        contact: list[bool] = []
        qref: list[int] = []
        k = 0
        q_cmd = 0
        t_end = self.t + max_s if max_s else math.inf
        while True:
            k += 1
            t = (k0 + k) * dt
            hand_in = p.hand_in(t)
            if skip_gaps and not hand_in and q_cmd == 0 and not contact[-1:] == [True]:
                nxt = p.next_hand_in(t)
                if nxt is not None and nxt - t > 2 * dt:
                    # the hand is out and the robot open until the next handshake: every tick
                    # reads 0 and commands 0, and ``stop`` is asked as each tick would ask it
                    n = int((nxt - t) / dt) - 1
                    done = False
                    for _ in range(n):
                        ts.append(t)
                        fh.append(0.0)
                        contact.append(False)
                        qref.append(0)
                        if stop(t, False) or t >= t_end:
                            done = True
                            break
                        k += 1
                        t = (k0 + k) * dt
                    delay.push(t - dt, 0.0)
                    p.rest(t - dt)
                    if done:
                        break
                    hand_in = p.hand_in(t)
            q = motor.position(t)
            fr, press = palm_contact(q - q0_true, hand_in, fr_of, c, preload, per_tick)
            squeeze = p.step(t, fr, hand_in)
            F_palm = squeeze + press if hand_in else 0.0
            reading = chain.evaluate(fsr.counts(F_palm, share1, share3))
            delay.push(t, reading.F_h)
            inp = TickInputs(t, None, reading.fsr_n, reading.F_h, delay.value_at(t),
                             reading.contact, int(q), 0)
            wanted: Command = mode_at(t).step(inp)
            q_cmd = envelope.command(wanted, t)
            motor.set_reference(q_cmd, t)
            ts.append(t)
            fh.append(reading.F_h)
            contact.append(reading.contact)
            qref.append(q_cmd)
            if stop(t, reading.contact) or t >= t_end:
                break
        self.t = ts[-1] if ts else self.t
        return {"t": np.array(ts), "F_h": np.array(fh), "contact": np.array(contact, bool),
                "q_ref": np.array(qref, float)}

    def _envelope(self) -> SafetyEnvelope:
        env = SafetyEnvelope(self.limits, HandLimits(0, self.limits.q_max))
        if self.q0 is not None:
            env.set_participant(self.q0, self.force_map)
        return env

    def _trial(self, plan: TrialPlan, cols: dict[str, np.ndarray]) -> Trial:
        name = f"{plan.index:02d}-{plan.kind}" + (f"-{plan.controller}" if plan.controller else "")
        return Trial(Path("sim") / self.profile.participant_id / f"{name}.csv", readers.SESSION,
                     self.profile.participant_id, plan.kind, plan.controller or "", plan.index,
                     cols["F_h"], cols["contact"], self.rate_hz, t=cols["t"], q_ref=cols["q_ref"],
                     q0=float(self.q0) if self.q0 is not None else None, columns=cols)

    # -- the phases ------------------------------------------------------------------------

    def calibrate_q0(self, spec: Any) -> None:
        """The manual (or automatic) q0 search, as the simulated operator ends it."""
        share = max(self.profile.fsr1_share, 1.0 - self.profile.fsr1_share,
                    self.profile.fsr3_share)
        contact_ticks = self.chain.contact_threshold_n / share / max(self._per_tick, 1e-12)
        if spec.mode == "hand_size":
            self.q0 = int(self.protocol.calibration.q0_by_hand_size[self.profile.hand_size])
        elif spec.mode == "auto":
            self.q0 = int(math.ceil(self.profile.q0 + contact_ticks))
        else:
            self.q0 = jog_q0(self.profile.q0, int(spec.coarse_step), int(spec.fine_step),
                             contact_ticks)

    def holds(self, plan: TrialPlan, spec: Any) -> Trial | None:
        """A step or pseudorandom trial: rest, each level for ``hold_s``, rest; mirroring."""
        p = self.participant
        t0 = self.t
        levels = [int(q) for q in plan.levels]
        if self.repeats_cap is not None and plan.repetition > self.repeats_cap:
            return None
        rest, hold = float(spec.rest_s), float(plan.hold_s or spec.hold_s)
        total = 2 * rest + len(levels) * hold
        p.set_task(behaviour_of(plan, self.protocol)[0], t0)
        modes = {q: HoldPosition(q) for q in {0, *levels}}
        level_col: list[int] = []
        current = {"mode": modes[0], "level": 0}

        def level_at(elapsed: float) -> int:
            if elapsed < rest:
                return 0
            k = int((elapsed - rest) // hold)
            return levels[k] if k < len(levels) else 0

        def mode_at(t: float) -> Any:
            mode = current["mode"]  # set_mode takes effect at the next tick, as in the loop
            level = level_at(t - t0 + 1e-9)
            if level != current["level"]:
                current["level"], current["mode"] = level, modes[level]
            level_col.append(level)  # the row's commanded level is already the new one
            return mode

        cols = self._loop(self._envelope(), mode_at, lambda t, c: t - t0 >= total - 1e-9,
                          None, skip_gaps=False)
        cols["level"] = np.array(level_col[:len(cols["t"])], float)
        p.set_task("idle", self.t)
        return self._trial(plan, cols)

    def user_study(self, plan: TrialPlan, spec: Any) -> tuple[Trial | None, readers.Response]:
        """One user-study trial until the participant is done (or a limit), then answers."""
        p = self.participant
        behaviour, planned = behaviour_of(plan, self.protocol)
        p.set_task(behaviour, self.t, controller=plan.controller, planned=planned)
        trial = None
        if self.force_controllers is None or plan.controller in self.force_controllers:
            mode = ControllerMode(self.controllers[plan.controller], self.force_map,
                                  self.q0 or 0, waiting_q=0,
                                  f_limit_n=self.protocol.safety.f_h_trip_n)
            self.delay.tau_s = self.protocol.delay_s
            self.delay.clear()
            t_start = self.t + START_PAUSE_S
            state = {"n": 0, "in": False}
            limit = int(spec.max_handshakes or 0)

            def stop(t: float, contact: bool) -> bool:
                if state["in"] and not contact:
                    state["n"] += 1
                state["in"] = contact
                if limit and state["n"] >= limit:
                    return True
                return t >= t_start and p.wants_trial_end(t)

            cols = self._loop(self._envelope(), lambda t: mode, stop,
                              float(spec.max_trial_s) if spec.max_trial_s else None,
                              skip_gaps=True)
            trial = self._trial(plan, cols)
        answers = p.likert(plan.controller)
        p.set_task("idle", self.t)
        return trial, readers.Response(self.profile.participant_id, plan.index,
                                       plan.controller or "", {k: float(v)
                                                               for k, v in answers.items()})

    def delay_preference(self, plan: TrialPlan, spec: Any) -> float:
        """C1 (or the phase's controller) with the slider moved as the participant asks."""
        p = self.participant
        p.set_task("handshakes", self.t, controller=plan.controller)
        mode = ControllerMode(self.controllers[plan.controller], self.force_map, self.q0 or 0,
                              waiting_q=0, f_limit_n=self.protocol.safety.f_h_trip_n)
        self.delay.clear()
        self.delay.tau_s = float(spec.start_s)
        state = {"due": self.t + START_PAUSE_S, "delay": float(spec.start_s)}

        def stop(t: float, contact: bool) -> bool:
            if t < state["due"]:
                return False
            state["due"] = t + SLIDER_INTERVAL_S
            current = state["delay"]
            move = p.delay_slider(current)
            if move:
                new = min(max(current + move * float(spec.step_s), spec.min_s), spec.max_s)
                state["delay"] = round(new, 6)
                self.delay.tau_s = state["delay"]
                return False
            return p.satisfied_with_delay(current)

        self._loop(self._envelope(), lambda t: mode, stop, float(spec.max_duration_s),
                   skip_gaps=False)
        p.set_task("idle", self.t)
        self.delay.tau_s = self.protocol.delay_s
        return float(state["delay"])

    # -- the session -----------------------------------------------------------------------

    def run(self) -> ParticipantRun:
        """Every trial of the protocol's schedule for this participant, in order. A trial is
        simulated by what its kind declares, not by its name: the q0 search if it provides
        q0, else by its analysis role (holds, handshakes, delays); a kind of another role
        (the FSR calibration) gives the analysis nothing here and is passed over."""
        pid = self.profile.participant_id
        schedule = build_schedule(self.protocol, pid, seed_override=self.order_seed)
        specs = {ph.name: ph for ph in self.protocol.phases}
        trials: list[Trial] = []
        responses: list[readers.Response] = []
        journal: list[dict] = []
        for plan in schedule.trials:
            spec = specs[plan.phase_name]
            roles = self.protocol.kind_of(plan.phase_name).roles
            self.t += START_PAUSE_S
            if (self.phases is not None and plan.kind not in self.phases
                    and not (roles.q0 == "provides" or roles.questionnaire)):
                continue  # not measured (the q0 and a questionnaire's answers always are)
            if roles.q0 == "provides":
                self.calibrate_q0(spec)
            elif roles.analysis == "holds":
                trial = self.holds(plan, spec)
                if trial is not None:
                    trials.append(trial)
            elif roles.analysis == "handshakes":
                trial, response = self.user_study(plan, spec)
                if trial is not None:
                    trials.append(trial)
                responses.append(response)
            elif roles.analysis == "delays":
                chosen = self.delay_preference(plan, spec)
                journal.append({"event": "delay_chosen", "delay_s": chosen})
        manifest = {"participant": pid, "q0": self.q0}
        session = Session(Path("sim") / pid, manifest, journal)
        return ParticipantRun(pid, self.profile, self.q0 or 0, trials, responses, session)
