"""A simulated participant: hand size, grip, the handshakes they make, the answers they give.

Who the participant is comes from the population model (``orchestrator.simulation.population``, its
parameters in ``protocols/simulation/population.yaml``); this module is how they behave. The
operator tells them what to do with a *behaviour*:

- ``idle``: hand out of the robot hand;
- ``still``: hand in and lying still (the q0 calibration);
- ``mirror``: hand in, squeezing back with the force felt (step and pseudorandom trials):
  target ``mirror_gain * F_felt(t - reaction)``;
- ``handshakes``: handshakes of about ``handshake_mean_s`` with gaps between, a planned
  number of them per trial when the trial has one (user study), else until told otherwise
  (delay test). In a handshake the grip follows the thesis's consensus hypothesis (ch. 5)::

      target = force_scale * (w_h * F_felt(t - reaction) + (1 - w_h) * F_int_h)

  with ``F_int_h`` the intrinsic grip, drawn afresh (``grip_cv``) for each handshake, and
  ``force_scale`` the person's strength, worn down by fatigue (``fatigue_per_min`` of grip
  time, down to ``fatigue_floor``);
- ``palm``: grasp and release the sensorized palm at levels of their own choosing (the FSR
  calibration);
- ``aim``: squeeze to a force target the experiment shows (``set_aim``).

The grip approaches its target with time constant ``grip_tau_s``; a steady grip still
fluctuates (a fast relative tremor and a slow relative drift, two Ornstein-Uhlenbeck
processes in log space, so a grip never lets go by itself) and saturates softly above
``grip_knee * max_grip_n``.

Everything is seeded and deterministic: separate random streams for the schedule, the grip
noise, the questionnaire and the slider, so asking a question never changes a force trace.
The participant advances only when ``SimWorld`` (or the fast path) steps it, on a fixed grid.
"""

from __future__ import annotations

import functools
import math
import random
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from orchestrator.simulation import likert as _likert

HAND_SIZE_Q0: dict[int, int] = {1: 8500, 2: 9000, 3: 10000, 4: 11000, 5: 12000}

BEHAVIOURS = frozenset({"idle", "still", "mirror", "handshakes", "palm", "aim"})
TASKS = BEHAVIOURS  # the name the experiment kinds use
_TRIAL_END_LINGER_S = 0.5  # after the last handshake, before saying "done"


def _shipped_likert_means() -> dict[str, tuple[float, ...]]:
    """The shipped population's table, for a profile made by hand without one."""
    from orchestrator.simulation.population_file import load

    return {str(c): tuple(m) for c, m in load()["likert"]["means"].items()}


def _locked(method):
    """Run under the participant's lock: the operator asks from another thread than the one
    the emulators step the world from."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        with self._lock:
            return method(self, *args, **kwargs)

    return wrapper


@dataclass(frozen=True, slots=True)
class ParticipantProfile:
    """Who the simulated participant is. Forces in N, times in s, closures in ticks.

    The defaults are one average participant; ``population.draw`` makes real ones.
    """

    participant_id: str = "sim"
    seed: int = 0
    hand_size: int = 3
    q0: int = 10000  # where the robot hand meets this hand (the thesis's map by hand size)
    force_scale: float = 1.0  # personal strength: multiplies the whole handshake grip
    F_int: float = 15.0  # intrinsic grip F_int_h at force_scale 1 (mean over handshakes)
    grip_cv: float = 0.25  # spread of F_int_h from one handshake to the next
    w_h: float = 0.4  # consensus weight: how much they follow the felt force
    anticipation: float = 0.8  # from the 2nd handshake of a trial: expect this share of the
    # force felt in the last one until the robot's own force is felt
    mirror_gain: float = 0.88  # how hard they squeeze back when told to mirror
    max_grip_n: float = 50.0  # comfortable maximum squeeze
    grip_knee: float = 0.75  # the grip saturates softly above knee * max_grip_n
    mirror_max_n: float = 48.0  # the most anyone squeezes back when told to mirror
    mirror_knee: float = 0.85  # ... saturating softly above knee * mirror_max_n
    reaction_s: float = 0.3  # delay before the felt force shapes the grip
    grip_tau_s: float = 0.2  # time constant of the grip response
    tremor_rel: float = 0.04  # fast relative fluctuation (SD as a fraction of the grip)
    tremor_tau_s: float = 0.08
    drift_rel: float = 0.14  # slow relative wander of a steady grip
    drift_tau_s: float = 0.8
    fatigue_per_min: float = 0.02  # share of force_scale lost per minute of gripping
    fatigue_floor: float = 0.7
    handshake_mean_s: float = 2.2
    handshake_cv: float = 0.25  # spread of single handshake durations
    gap_mean_s: float = 1.5  # hand out between handshakes
    gap_cv: float = 0.3
    handshakes_per_trial: float = 8.0
    handshakes_per_trial_sd: float = 1.5
    preferred_delay_s: float = 0.12
    delay_jnd_s: float = 0.015  # a delay this close to the preferred one feels right
    delay_judge_s: float = 0.8  # handshake time a delay must be felt before judging it
    fsr1_share: float = 0.55  # of the FSR1 + FSR2 gram-force sum, where the palm presses
    fsr3_share: float = 0.2  # FSR3, at the palm's edge, relative to the same sum
    grasp_range_n: tuple[float, float] = (3.0, 45.0)  # FSR calibration grasp levels
    likert_offset: float = 0.0  # general leniency on every question
    likert_question_offsets: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    likert_taste_sd: float = 0.45  # lasting like/dislike of a controller, per question
    likert_noise_sd: float = 0.7  # per answer
    likert_person_sd: float = 0.67  # population SD of leniency + question offset
    likert_discrimination: float = 1.0  # how far apart the controllers feel
    likert_means: tuple[tuple[str, tuple[float, ...]], ...] = ()  # controller -> Q1..Q5


@dataclass(slots=True)
class _Segment:
    """One stretch of hand-in time: a handshake, or a grasp of the sensorized palm."""

    start: float
    end: float
    level: float = 0.0  # this handshake's F_int_h, or the grasp force (palm)


@dataclass(slots=True)
class _Task:
    behaviour: str
    t_start: float
    controller: str | None
    planned: int | None = None  # handshakes planned for this trial, when it plans them
    segments: list[_Segment] = field(default_factory=list)
    cursor: int = 0


class SimulatedParticipant:
    """The participant the dry run shakes hands with; stepped by ``SimWorld``."""

    def __init__(self, profile: ParticipantProfile, step_s: float = 0.005, *,
                 alone: bool = False) -> None:
        """``alone``: only one thread ever asks this participant (the fast path), so the
        methods asked every tick skip the lock that a dry run's threads share."""
        if step_s <= 0:
            raise ValueError(f"step must be positive, got {step_s!r}")
        self.profile = profile
        self.step_s = float(step_s)
        key = f"{profile.seed}:{profile.participant_id}"
        self._rng_schedule = random.Random(f"schedule:{key}")
        self._rng_noise = random.Random(f"noise:{key}")
        self._rng_likert = random.Random(f"likert:{key}")
        self._rng_slider = random.Random(f"slider:{key}")
        n = max(0, round(profile.reaction_s / self.step_s))
        self._felt: deque[float] = deque([0.0] * (n + 1), maxlen=n + 1)
        self._alpha = 1.0 - math.exp(-self.step_s / profile.grip_tau_s)
        self._tremor_a = math.exp(-self.step_s / profile.tremor_tau_s)
        self._tremor_b = profile.tremor_rel * math.sqrt(1.0 - self._tremor_a**2)
        self._drift_a = math.exp(-self.step_s / profile.drift_tau_s)
        self._drift_b = profile.drift_rel * math.sqrt(1.0 - self._drift_a**2)
        self._fluct_half_var = 0.5 * (profile.tremor_rel**2 + profile.drift_rel**2)
        self._knee = profile.grip_knee * profile.max_grip_n
        self._soft = max(profile.max_grip_n - self._knee, 1e-9)
        self._mknee = profile.mirror_knee * profile.mirror_max_n
        self._msoft = max(profile.mirror_max_n - self._mknee, 1e-9)
        self._grip = 0.0
        self._tremor = 0.0
        self._drift = 0.0
        self._now = -math.inf
        self._in_time = 0.0  # total hand-in time, for judging a delay only once felt
        self._grip_time = 0.0  # time spent squeezing in handshakes: what tires the hand
        self._expect = 0.0  # the force felt in the last handshake of this trial (mean)
        self._felt_sum = 0.0
        self._felt_n = 0
        self._seg_seen: _Segment | None = None
        self._delay_seen: float | None = None
        self._delay_seen_at = 0.0
        self._log: list[tuple[float, float]] = []  # handshakes of finished tasks
        self._task = _Task("idle", 0.0, None)
        self._aim_n = 0.0
        self._lock = threading.RLock()
        self._advance_world: Callable[[float], None] | None = None
        if alone:
            for name in _LOCKED:
                setattr(self, name, getattr(type(self), name).__wrapped__.__get__(self))

    def bind(self, advance_world: Callable[[float], None]) -> threading.RLock:
        """Called by ``SimWorld``: ``set_task`` first brings the world up to its time (so the
        past is integrated under the old task); returns the lock the world must share."""
        if self._advance_world is not None:
            raise ValueError("this participant already lives in a SimWorld")
        self._advance_world = advance_world
        return self._lock

    # -- the behaviour the simulated operator asks for -----------------------------------------

    @property
    def task(self) -> str:
        """The behaviour the participant shows now (one of BEHAVIOURS)."""
        return self._task.behaviour

    @_locked
    def set_task(self, behaviour: str, t: float, controller: str | None = None,
                 planned: bool = False) -> None:
        """From ``t`` on, show ``behaviour`` (one of BEHAVIOURS); ``controller`` names the
        controller the trial runs; ``planned``: the trial has a planned number of handshakes
        (the participant says when they are done), else they shake hands until told."""
        if behaviour not in BEHAVIOURS:
            raise ValueError(f"unknown behaviour {behaviour!r}; known: {sorted(BEHAVIOURS)}")
        if self._advance_world is not None:
            self._advance_world(t)
        self._close_task(t)
        count = None
        if behaviour == "handshakes" and planned:
            p = self.profile
            count = max(2, round(self._rng_schedule.gauss(p.handshakes_per_trial,
                                                          p.handshakes_per_trial_sd)))
        self._task = _Task(behaviour, float(t), controller, count)
        self._now = max(self._now, t)
        self._expect, self._felt_sum, self._felt_n, self._seg_seen = 0.0, 0.0, 0, None

    @_locked
    def set_aim(self, target_n: float) -> None:
        """In an ``aim`` task: the force the participant tries to squeeze from now on."""
        self._aim_n = max(0.0, float(target_n))

    def _close_task(self, t: float) -> None:
        """Keep the finished task's handshakes in the log; one in progress ends at ``t``."""
        task = self._task
        if task.behaviour != "handshakes":
            return
        for seg in task.segments:
            if seg.start >= t:
                break
            self._log.append((seg.start, min(seg.end, t)))

    # -- the schedule of hand-in stretches ---------------------------------------------------

    def _duration(self, mean: float, cv: float) -> float:
        sigma2 = math.log(1.0 + cv * cv)
        return self._rng_schedule.lognormvariate(math.log(mean) - sigma2 / 2, math.sqrt(sigma2))

    def _extend(self, task: _Task, t: float) -> None:
        """Draw stretches until one ends after ``t`` (or the trial's handshakes are planned)."""
        segs = task.segments
        p = self.profile
        while not segs or segs[-1].end <= t:
            if task.planned is not None and len(segs) >= task.planned:
                return
            last_end = segs[-1].end if segs else task.t_start
            if task.behaviour == "palm":
                start = last_end + self._rng_schedule.uniform(0.6, 1.2)
                end = start + self._rng_schedule.uniform(1.5, 2.5)
                level = self._rng_schedule.uniform(*p.grasp_range_n)
                segs.append(_Segment(start, end, level))
            else:
                start = last_end + self._duration(p.gap_mean_s, p.gap_cv)
                end = start + self._duration(p.handshake_mean_s, p.handshake_cv)
                segs.append(_Segment(start, end, self._duration(p.F_int, p.grip_cv)))

    def _segment_at(self, t: float) -> _Segment | None:
        task = self._task
        segs = task.segments
        i = task.cursor
        if i < len(segs):  # fast path: time moved on within the stretch or gap at the cursor
            seg = segs[i]
            if seg.end > t and (i == 0 or segs[i - 1].end <= t):
                return seg if seg.start <= t else None
        self._extend(task, t)
        while i < len(segs) and segs[i].end <= t:
            i += 1
        while i > 0 and segs[i - 1].end > t:
            i -= 1
        task.cursor = i
        if i < len(segs) and segs[i].start <= t:
            return segs[i]
        return None

    def hand_in(self, t: float) -> bool:
        """Whether the hand is in the robot hand (or on the sensorized palm) at ``t``."""
        behaviour = self._task.behaviour
        if behaviour == "idle":
            return False
        if behaviour == "handshakes" or behaviour == "palm":
            return self._segment_at(t) is not None
        return True

    def next_hand_in(self, t: float) -> float | None:
        """When the hand next goes in after ``t`` (a handshake or palm behaviour with the hand
        out at ``t``); None when it is in, or never goes in again in this task."""
        task = self._task
        if task.behaviour not in ("handshakes", "palm") or self._segment_at(t) is not None:
            return None
        i = task.cursor
        return task.segments[i].start if i < len(task.segments) else None

    def rest(self, t: float) -> None:
        """Skip to ``t`` with the hand out (the fast path's gaps): nothing felt, no grip."""
        self._now = max(self._now, t)
        self._felt.extend([0.0] * len(self._felt))
        self._grip = 0.0

    # -- the grip, one world step at a time --------------------------------------------------

    def fatigue(self) -> float:
        """The share of ``force_scale`` left after the gripping done so far."""
        p = self.profile
        return max(p.fatigue_floor, 1.0 - p.fatigue_per_min * self._grip_time / 60.0)

    def step(self, t: float, F_felt: float, hand_in: bool | None = None) -> float:
        """Advance one step to ``t`` feeling ``F_felt`` (N) now; return the squeeze (N).

        ``hand_in`` is ``self.hand_in(t)`` when the caller already asked it.
        """
        self._now = t
        self._felt.append(F_felt)
        felt = self._felt[0]  # what the hand felt one reaction time ago
        behaviour = self._task.behaviour
        if hand_in is None:
            hand_in = self.hand_in(t)
        if not hand_in:
            self._grip = 0.0
            return 0.0
        self._in_time += self.step_s
        if behaviour == "still":
            self._grip = 0.0  # lying still while the operator closes the hand
            return 0.0
        p = self.profile
        if behaviour == "mirror":
            target = p.mirror_gain * felt
        elif behaviour == "aim":
            target = self._aim_n
        else:
            seg = self._segment_at(t)
            level = seg.level  # type: ignore[union-attr]
            if behaviour == "palm":
                target = level
            else:
                if seg is not self._seg_seen:  # a new handshake: remember the last one's force
                    if self._felt_n:
                        self._expect = self._felt_sum / self._felt_n
                    self._seg_seen, self._felt_sum, self._felt_n = seg, 0.0, 0
                self._felt_sum += felt
                self._felt_n += 1
                self._grip_time += self.step_s
                expected = p.anticipation * self._expect
                follow = felt if felt > expected else expected
                target = p.force_scale * self.fatigue() * (p.w_h * follow + (1.0 - p.w_h) * level)
        self._grip += (target - self._grip) * self._alpha
        grip = self._grip
        knee, soft = (self._mknee, self._msoft) if behaviour == "mirror" else (
            self._knee, self._soft)
        if grip > knee:  # soft saturation towards the comfortable maximum
            grip = knee + soft * math.tanh((grip - knee) / soft)
        # the fluctuations only evolve while gripping: nothing to waver with an empty hand
        gauss = self._rng_noise.gauss
        self._tremor = self._tremor_a * self._tremor + self._tremor_b * gauss(0.0, 1.0)
        self._drift = self._drift_a * self._drift + self._drift_b * gauss(0.0, 1.0)
        # relative, in log space: a grip wavers but never lets go by itself
        squeeze = grip * math.exp(self._tremor + self._drift - self._fluct_half_var)
        return squeeze if squeeze > 0.0 else 0.0

    # -- what the operator asks --------------------------------------------------------------

    def _finished(self, t: float) -> list[_Segment]:
        task = self._task
        if task.behaviour != "handshakes":
            return []
        self._extend(task, t)
        return [s for s in task.segments if s.end <= t]

    @property
    @_locked
    def handshakes_done(self) -> int:
        """Handshakes finished in the current task, as of the last time the participant saw."""
        return len(self._finished(self._now))

    @_locked
    def handshake_log(self, t: float) -> list[tuple[float, float]]:
        """(start, end) of every handshake finished by ``t``, over all tasks so far."""
        return [s for s in self._log if s[1] <= t] + [
            (s.start, s.end) for s in self._finished(t)
        ]

    @_locked
    def wants_trial_end(self, t: float) -> bool:
        """True once a trial's planned handshakes are done and the hand is out."""
        self._now = max(self._now, t)
        task = self._task
        if task.planned is None:
            return False
        # asked every tick: index the time-ordered stretches instead of listing the finished
        self._extend(task, t)
        segs, n = task.segments, task.planned
        if len(segs) < n or segs[n - 1].end > t:
            return False
        k = n  # stretches finished by t: segs[:k]
        while k < len(segs) and segs[k].end <= t:
            k += 1
        return t >= segs[k - 1].end + _TRIAL_END_LINGER_S

    @property
    def planned_handshakes(self) -> int | None:
        """How many handshakes the participant means to make in this trial (None: unplanned)."""
        return self._task.planned

    @_locked
    def likert(self, controller: str | None = None) -> dict[str, int]:
        """Answers Q1..Q5 (1..7) after a trial with ``controller`` (the task's by default)."""
        controller = controller if controller is not None else self._task.controller
        p = self.profile
        table = dict(p.likert_means) or _shipped_likert_means()
        sd = math.sqrt(p.likert_person_sd**2 + p.likert_taste_sd**2 + p.likert_noise_sd**2)
        base = _likert.base_means(controller, table)
        grand = _likert.neutral_means(table)
        taste = _likert.taste(p.seed, p.participant_id, controller, p.likert_taste_sd)
        k = p.likert_discrimination
        out = {}
        for i, q in enumerate(_likert.QUESTIONS):
            g = _likert.latent_mean(grand[i], sd)
            mean = g + k * (_likert.latent_mean(base[i], sd) - g)
            out[q] = _likert.answer(
                mean + p.likert_offset + p.likert_question_offsets[i] + taste[i],
                p.likert_noise_sd, self._rng_likert)
        return out

    def _has_felt(self, delay_s: float) -> bool:
        """Whether this delay has been felt for ``delay_judge_s`` of handshaking since it was
        first put to the participant (a new value starts the count again)."""
        if delay_s != self._delay_seen:
            self._delay_seen, self._delay_seen_at = delay_s, self._in_time
        return self._in_time - self._delay_seen_at >= self.profile.delay_judge_s

    @_locked
    def satisfied_with_delay(self, current_delay_s: float) -> bool:
        """True when ``current_delay_s``, once felt, feels like the preferred delay."""
        p = self.profile
        felt = self._has_felt(current_delay_s)
        return felt and abs(current_delay_s - p.preferred_delay_s) <= p.delay_jnd_s

    @_locked
    def delay_slider(self, current_delay_s: float) -> int:
        """Which way they would move the slider: +1 longer, -1 shorter, 0 leave it (it feels
        right, or they have not shaken hands long enough with it to tell yet)."""
        if not self._has_felt(current_delay_s) or self.satisfied_with_delay(current_delay_s):
            return 0
        p = self.profile
        diff = p.preferred_delay_s - current_delay_s
        perceived = diff + self._rng_slider.gauss(0.0, p.delay_jnd_s / 3.0)
        if perceived == 0.0:
            perceived = diff
        return 1 if perceived > 0 else -1


# the methods under the participant's lock (``_locked``), which ``alone`` binds without it
_LOCKED = tuple(name for name, value in vars(SimulatedParticipant).items()
                if callable(value) and hasattr(value, "__wrapped__"))
