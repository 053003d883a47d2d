"""A simulated participant: hand size, grip, the handshakes they make, the answers they give.

The grip follows the thesis's consensus hypothesis (ch. 5): a first-order response towards

    target = w_h * F_felt(t - reaction) + (1 - w_h) * F_int_h

where ``F_int_h`` is the participant's intrinsic grip, drawn afresh (``grip_cv``) for each
handshake since no two handshakes are alike, and ``F_felt`` is the robot's force on the hand.
In step and pseudorandom trials the participant is told to squeeze back with the force they
feel, so the target is ``mirror_gain * F_felt``; in the q0 calibration the hand lies still
(no squeeze); in the FSR calibration they grasp and release the sensorized palm at levels of
their own choosing. In the user study and the delay test they make handshakes: hand in for
about 2.2 s, out for a gap, about 8 per user-study trial.

Noise is signal dependent (a relative tremor, an Ornstein-Uhlenbeck process of time constant
``noise_tau_s``): a still hand reads 0, a firm grip wavers by a few percent.

Everything is seeded and deterministic: separate random streams for the schedule, the grip
noise, the questionnaire and the slider, so asking a question never changes a force trace.
The participant advances only when ``SimWorld`` steps it, on the world's fixed grid.
"""

from __future__ import annotations

import functools
import math
import random
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from hardware.sim import likert as _likert

HAND_SIZE_Q0: dict[int, int] = {1: 8500, 2: 9000, 3: 10000, 4: 11000, 5: 12000}

# What the participant can be asked to do (the experiment kinds say which they need):
# idle (hand out), still (hand in, lying still: q0 calibration), mirror (squeeze back with
# the force felt: step and pseudorandom holds), handshakes (hand in and out, gripping by the
# consensus law), palm (grasp and release the sensorized palm), aim (squeeze to a force
# target the experiment shows, ``set_aim``).
TASKS = frozenset({"idle", "still", "mirror", "handshakes", "palm", "aim"})
_MIRROR_TASKS = frozenset({"mirror"})
_HANDSHAKE_TASKS = frozenset({"handshakes"})
_TRIAL_END_LINGER_S = 0.5  # after the last handshake, before saying "done"


def _clip(x: float, lo: float, hi: float) -> float:
    return min(hi, max(lo, x))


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
    """Who the simulated participant is. Forces in N, times in s, closures in ticks."""

    participant_id: str = "sim"
    seed: int = 0
    hand_size: int = 3
    q0: int = 10000  # where the robot hand meets this hand (the thesis's map by hand size)
    F_int: float = 24.0  # intrinsic grip force F_int_h (mean over handshakes)
    grip_cv: float = 0.35  # spread of F_int_h from one handshake to the next
    w_h: float = 0.5  # consensus weight: how much they mirror the felt force
    mirror_gain: float = 0.9  # how hard they squeeze back when told to mirror
    reaction_s: float = 0.3  # delay before the felt force shapes the grip
    grip_tau_s: float = 0.2  # time constant of the grip response
    noise_rel: float = 0.06  # relative tremor (SD as a fraction of the grip)
    noise_tau_s: float = 0.3
    handshake_mean_s: float = 2.2
    handshake_cv: float = 0.25  # spread of single handshake durations
    gap_mean_s: float = 1.5  # hand out between handshakes
    handshakes_per_trial: float = 8.0
    preferred_delay_s: float = 0.12
    delay_jnd_s: float = 0.015  # a delay this close to the preferred one feels right
    delay_judge_s: float = 0.8  # handshake time a delay must be felt before judging it
    fsr1_share: float = 0.55  # of the FSR1 + FSR2 gram-force sum, where the palm presses
    fsr3_share: float = 0.2  # FSR3, at the palm's edge, relative to the same sum
    grasp_range_n: tuple[float, float] = (3.0, 45.0)  # FSR calibration grasp levels
    likert_offset: float = 0.0  # general leniency on every question
    likert_question_offsets: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    likert_taste_sd: float = 0.55  # lasting like/dislike of a controller, per question
    likert_noise_sd: float = 0.9  # per answer

    @classmethod
    def draw(cls, participant_id: str, seed: int) -> ParticipantProfile:
        """A plausible participant, the same one for the same id and seed."""
        r = random.Random(f"profile:{seed}:{participant_id}")
        hand_size = r.choices((1, 2, 3, 4, 5), weights=(1, 2, 3, 2, 1))[0]
        return cls(
            participant_id=participant_id,
            seed=seed,
            hand_size=hand_size,
            q0=HAND_SIZE_Q0[hand_size],
            F_int=_clip(r.gauss(24.0, 6.0), 8.0, 45.0),
            w_h=_clip(r.gauss(0.5, 0.12), 0.15, 0.8),
            mirror_gain=_clip(r.gauss(0.9, 0.08), 0.6, 1.2),
            reaction_s=r.uniform(0.2, 0.4),
            grip_tau_s=_clip(r.gauss(0.2, 0.05), 0.08, 0.4),
            noise_rel=_clip(r.gauss(0.06, 0.02), 0.01, 0.15),
            handshake_mean_s=_clip(r.gauss(2.2, 0.3), 1.2, 3.5),
            gap_mean_s=_clip(r.gauss(1.5, 0.4), 0.6, 3.0),
            handshakes_per_trial=_clip(r.gauss(8.0, 1.2), 4.0, 12.0),
            preferred_delay_s=_clip(r.gauss(0.12, 0.035), 0.03, 0.3),
            delay_jnd_s=r.uniform(0.01, 0.02),
            fsr1_share=_clip(r.gauss(0.55, 0.05), 0.35, 0.75),
            fsr3_share=r.uniform(0.1, 0.3),
            likert_offset=r.gauss(0.0, 0.6),
            likert_question_offsets=tuple(r.gauss(0.0, 0.3) for _ in range(5)),
        )


@dataclass(slots=True)
class _Segment:
    """One stretch of hand-in time: a handshake, or a grasp of the sensorized palm."""

    start: float
    end: float
    level: float = 0.0  # this handshake's F_int_h, or the grasp force (FSR calibration)


@dataclass(slots=True)
class _Task:
    kind: str
    t_start: float
    controller: str | None
    planned: int | None = None  # handshakes planned for a user-study trial
    segments: list[_Segment] = field(default_factory=list)
    cursor: int = 0


class SimulatedParticipant:
    """The participant the dry run shakes hands with; stepped by ``SimWorld``."""

    def __init__(self, profile: ParticipantProfile, step_s: float = 0.005) -> None:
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
        self._noise_a = math.exp(-self.step_s / profile.noise_tau_s)
        self._noise_b = profile.noise_rel * math.sqrt(1.0 - self._noise_a**2)
        self._grip = 0.0
        self._noise = 0.0
        self._now = -math.inf
        self._in_time = 0.0  # total hand-in time, for judging a delay only once felt
        self._delay_seen: float | None = None
        self._delay_seen_at = 0.0
        self._log: list[tuple[float, float]] = []  # handshakes of finished tasks
        self._task = _Task("idle", 0.0, None)
        self._aim_n = 0.0
        self._lock = threading.RLock()
        self._advance_world: Callable[[float], None] | None = None

    def bind(self, advance_world: Callable[[float], None]) -> threading.RLock:
        """Called by ``SimWorld``: ``set_task`` first brings the world up to its time (so the
        past is integrated under the old task); returns the lock the world must share."""
        if self._advance_world is not None:
            raise ValueError("this participant already lives in a SimWorld")
        self._advance_world = advance_world
        return self._lock

    # -- the task the simulated operator sets ------------------------------------------------

    @property
    def task(self) -> str:
        """The kind of task the participant is doing now."""
        return self._task.kind

    @_locked
    def set_task(self, kind: str, t: float, controller: str | None = None,
                 planned: bool = False) -> None:
        """From ``t`` on, do ``kind`` (one of TASKS); ``controller`` names the controller felt;
        ``planned``: a handshakes trial where the participant decides how many to make."""
        if kind not in TASKS:
            raise ValueError(f"unknown task {kind!r}; known: {sorted(TASKS)}")
        if self._advance_world is not None:
            self._advance_world(t)
        self._close_task(t)
        count = None
        if planned and kind in _HANDSHAKE_TASKS:
            mean = self.profile.handshakes_per_trial
            count = max(2, round(self._rng_schedule.gauss(mean, 1.5)))
        self._task = _Task(kind, float(t), controller, count)
        self._now = max(self._now, t)

    @_locked
    def set_aim(self, target_n: float) -> None:
        """In an ``aim`` task: the force the participant tries to squeeze from now on."""
        self._aim_n = max(0.0, float(target_n))

    def _close_task(self, t: float) -> None:
        """Keep the finished task's handshakes in the log; one in progress ends at ``t``."""
        task = self._task
        if task.kind not in _HANDSHAKE_TASKS:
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
            if task.kind == "palm":
                start = last_end + self._rng_schedule.uniform(0.6, 1.2)
                end = start + self._rng_schedule.uniform(1.5, 2.5)
                level = self._rng_schedule.uniform(*p.grasp_range_n)
                segs.append(_Segment(start, end, level))
            else:
                start = last_end + self._duration(p.gap_mean_s, 0.3)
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
        kind = self._task.kind
        if kind == "idle":
            return False
        if kind in _HANDSHAKE_TASKS or kind == "palm":
            return self._segment_at(t) is not None
        return True

    # -- the grip, one world step at a time --------------------------------------------------

    def step(self, t: float, F_felt: float, hand_in: bool | None = None) -> float:
        """Advance one step to ``t`` feeling ``F_felt`` (N) now; return the squeeze (N).

        ``hand_in`` is ``self.hand_in(t)`` when the caller already asked it.
        """
        self._now = t
        self._felt.append(F_felt)
        felt = self._felt[0]  # what the hand felt one reaction time ago
        kind = self._task.kind
        if hand_in is None:
            hand_in = self.hand_in(t)
        if not hand_in:
            self._grip = 0.0
            return 0.0
        self._in_time += self.step_s
        if kind == "still":
            self._grip = 0.0  # lying still while the operator closes the hand
            return 0.0
        p = self.profile
        if kind in _MIRROR_TASKS:
            target = p.mirror_gain * felt
        elif kind == "aim":
            target = self._aim_n
        else:
            level = self._segment_at(t).level  # type: ignore[union-attr]
            if kind == "palm":
                target = level
            else:
                target = p.w_h * felt + (1.0 - p.w_h) * level
        self._grip += (target - self._grip) * self._alpha
        # the tremor only evolves while gripping: nothing to waver with an empty hand
        noise = self._noise_a * self._noise + self._noise_b * self._rng_noise.gauss(0.0, 1.0)
        self._noise = noise
        squeeze = self._grip * (1.0 + noise)
        return squeeze if squeeze > 0.0 else 0.0

    # -- what the operator asks --------------------------------------------------------------

    def _finished(self, t: float) -> list[_Segment]:
        task = self._task
        if task.kind not in _HANDSHAKE_TASKS:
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
        """True once a user-study trial's planned handshakes are done and the hand is out."""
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
        """How many handshakes the participant means to make in this user-study trial."""
        return self._task.planned

    @_locked
    def likert(self, controller: str | None = None) -> dict[str, int]:
        """Answers Q1..Q5 (1..7) after a trial with ``controller`` (the task's by default)."""
        controller = controller if controller is not None else self._task.controller
        p = self.profile
        base = _likert.base_means(controller)
        taste = _likert.taste(p.seed, p.participant_id, controller, p.likert_taste_sd)
        return {
            q: _likert.answer(
                base[i] + p.likert_offset + p.likert_question_offsets[i] + taste[i],
                p.likert_noise_sd,
                self._rng_likert,
            )
            for i, q in enumerate(_likert.QUESTIONS)
        }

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
