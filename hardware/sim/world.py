"""The simulated world both emulators share: the motor, the participant's hand, the sensors.

``SimWorld`` is the ``HandPhysics`` the SoftHand emulator drives and the ``SensorPhysics``
the sensor-board emulator samples. It integrates lazily on a fixed grid (``step_s`` of the
participant, 5 ms by default), in time order, whichever emulator asks first; a question
about a time already passed is answered with the latest state.

The physics (thesis 2.3, 4.5-4.6, and the model of the palm):

- the robot hand meets the participant's hand at ``q0``. Below it, or with the hand out,
  the robot's force on the hand is 0; past it ``F_r = force_map^-1(q - q0)`` with ``q`` the
  measured closure. The motor's current rises with ``F_r`` (its ``load`` callback);
- the participant's squeeze responds to the felt ``F_r`` (``SimulatedParticipant``);
- the palm sensors see ``F_palm = squeeze + press``: the robot's fingers press the hand
  onto the palm, ``press = palm_coupling * F_r + palm_preload_n * min(1, (q - q0) /
  preload_ticks)`` past q0 (0 before). The preload is the soft tissue's first, steep
  resistance: a passive hand reads contact within a few tens of ticks past q0, so the
  automatic q0 calibration lands close to q0. ``F_palm`` is what the orchestrator's F_h
  estimates (``true_F_h``); ``palm_coupling`` is kept small (0.1) so the follower's loop gain
  ``w_h + palm_coupling`` stays below 1;
- ``F_palm`` reaches the ADC through the inverse sensor chain (``fsr_physics``); a 4th
  channel, when asked for, is the sensorized palm's load cell reading ``F_palm``.
"""

from __future__ import annotations

import math
import random
import threading
from collections.abc import Callable
from typing import Any, Protocol

from hardware.base import DEVICE_Q_MAX, Clock
from hardware.fsr.model import THESIS_FORCE_MAP, THESIS_FSR_CUBIC, FsrConversion, OriginCubic
from hardware.sim import registry
from hardware.sim.fsr_physics import InverseFsrChain, LoadCell, TabulatedInverse
from hardware.sim.motor import MotorPlant


class Occupant(Protocol):
    """What the world needs of the hand in the robot hand (the simulated participant of
    ``orchestrator/simulation/participant.py``): who they are, their time step, and their
    squeeze, step by step on the world's grid."""

    profile: Any  # participant_id, seed, q0, fsr1_share, fsr3_share
    step_s: float

    def bind(self, advance_world: Callable[[float], None]) -> threading.RLock: ...
    def hand_in(self, t: float) -> bool: ...
    def step(self, t: float, F_felt: float, hand_in: bool | None = None) -> float: ...
    def set_task(self, kind: str, t: float, controller: str | None = None,
                 planned: bool = False) -> None: ...
    def handshake_log(self, t: float) -> list[tuple[float, float]]: ...


def palm_contact(d: float, hand_in: bool, fr_of: Callable[[float], float], coupling: float,
                 preload: float, per_tick: float) -> tuple[float, float]:
    """(the robot's squeeze F_r, the palm press on the FSRs) at a closure ``d`` ticks past
    q0: the press is ``coupling`` of F_r plus a preload reached linearly over the first ticks
    of contact. Zero when the hand is out or the robot does not touch it. Pure; the world and
    the population's fast path both call it."""
    if hand_in and d > 0.0:
        fr = fr_of(d)
        return fr, coupling * fr + (preload if per_tick * d >= preload else per_tick * d)
    return 0.0, 0.0


class SimWorld:
    """Motor + participant + sensors on one clock; implements HandPhysics and SensorPhysics."""

    def __init__(
        self,
        clock: Clock,
        participant: Occupant,
        motor: MotorPlant | None = None,
        force_map: OriginCubic = THESIS_FORCE_MAP,
        conversion: FsrConversion = FsrConversion(),  # noqa: B008 - frozen, immutable
        fsr_cubic: OriginCubic = THESIS_FSR_CUBIC,
        channels: int = 3,
        load_cell: LoadCell = LoadCell(),  # noqa: B008 - frozen, immutable
        *,
        q_max: int = DEVICE_Q_MAX,
        palm_coupling: float = 0.1,
        palm_preload_n: float = 0.5,
        preload_ticks: float = 50.0,
        contact_threshold_n: float = 0.1,
        adc_noise_counts: float = 0.0,
        saturation_gf: float = 1600.0,
    ) -> None:
        if channels < 3:
            raise ValueError(f"the board has at least 3 FSR channels, got {channels}")
        self.clock = clock
        self.participant = participant
        self.channels = int(channels)
        self.load_cell = load_cell
        self.palm_coupling = float(palm_coupling)
        self.palm_preload_n = float(palm_preload_n)
        self._preload_per_tick = self.palm_preload_n / max(float(preload_ticks), 1e-9)
        self.contact_threshold_n = float(contact_threshold_n)
        self.adc_noise_counts = float(adc_noise_counts)
        self.q0 = float(participant.profile.q0)
        t0 = clock.now()
        if motor is None:
            motor = MotorPlant(q_max=q_max, load=self._load, t_start=t0)
        else:
            motor.load = self._load
        self.motor = motor
        self._fr_of = TabulatedInverse(force_map, max(float(q_max), 1.0), 1.0)
        self.fsr = InverseFsrChain(conversion, fsr_cubic, saturation_gf=saturation_gf)
        self._rng_adc = random.Random(
            f"adc:{participant.profile.seed}:{participant.profile.participant_id}"
        )
        self._dt = participant.step_s
        self._k = math.floor(t0 / self._dt + 1e-9)
        # one lock for world and participant: emulators and operator may be on other threads
        self._lock = participant.bind(self._advance)
        # state at grid point k
        self._q = 0.0
        self._in = False
        self._F_r = 0.0
        self._squeeze = 0.0
        self._F_palm = 0.0
        self._counts_k = -1
        self._t_asked = math.nan  # the time _advance was last called with (nan: never)
        self._counts: tuple[int, ...] = (0,) * self.channels

    # -- integration -----------------------------------------------------------------------

    def robot_force(self, q: float, hand_in: bool = True) -> float:
        """F_r (N) on the hand at closure ``q``: 0 below q0 or with the hand out (2.3, 4.6)."""
        d = q - self.q0
        if not hand_in or d <= 0.0:
            return 0.0
        return self._fr_of(d)

    def _load(self, q: float, t: float) -> float:
        """The motor's load callback: the force the hand's fingers push against."""
        hand_in = self.participant.hand_in(t)
        d = q - self.q0  # robot_force, inline: asked at every measurement
        if not hand_in or d <= 0.0:
            return 0.0
        return self._fr_of(d)

    def _advance(self, t: float) -> None:
        """Step the world on its grid up to the last grid point <= ``t`` (never backwards)."""
        self._t_asked = t  # a second question at the same time needs no _advance
        k_target = math.floor(t / self._dt + 1e-9)
        if k_target <= self._k:
            return
        p = self.participant
        motor = self.motor
        dt = self._dt
        c = self.palm_coupling
        preload, per_tick = self.palm_preload_n, self._preload_per_tick
        fr_of = self._fr_of
        q0 = self.q0
        for k in range(self._k + 1, k_target + 1):
            tk = k * dt
            q = motor.position(tk)
            hand_in = p.hand_in(tk)
            fr, press = palm_contact(q - q0, hand_in, fr_of, c, preload, per_tick)
            squeeze = p.step(tk, fr, hand_in)
            self._q = q
            self._in = hand_in
            self._F_r = fr
            self._squeeze = squeeze
            self._F_palm = squeeze + press if hand_in else 0.0
        self._k = k_target

    def set_task(self, kind: str, t: float, controller: str | None = None,
                 planned: bool = False) -> None:
        """Give the participant ``kind`` from ``t`` on (the same as ``participant.set_task``: the
        world is first brought up to ``t`` under the old task)."""
        self.participant.set_task(kind, t, controller, planned)

    # -- HandPhysics -----------------------------------------------------------------------

    def set_reference(self, q_ref: int, t: float) -> None:
        """The hand's position controller follows ``q_ref`` from ``t`` on."""
        with self._lock:
            if t != self._t_asked:  # the emulators ask up to 3 times a tick at the same time
                self._advance(t)
            self.motor.set_reference(q_ref, t)

    def measure(self, t: float) -> tuple[int, int]:
        """(q_output ticks, motor current mA) at ``t``."""
        with self._lock:
            if t != self._t_asked:
                self._advance(t)
            return self.motor.measure(t)

    def position(self, t: float) -> float:
        """Closure (ticks) at ``t``."""
        with self._lock:
            self._advance(t)
            return self.motor.position(t)

    # -- SensorPhysics ---------------------------------------------------------------------

    def adc_counts(self, t: float) -> tuple[int, ...]:
        """ADC counts of FSR1, FSR2, FSR3 (and the load cell as a 4th channel) at ``t``."""
        with self._lock:
            if t != self._t_asked:
                self._advance(t)
            if self._counts_k == self._k:  # same grid point: the same reading
                return self._counts
            prof = self.participant.profile
            F = self._F_palm
            counts: tuple[int, ...] = self.fsr.counts(
                F, prof.fsr1_share, prof.fsr3_share, self.adc_noise_counts, self._rng_adc
            )
            if self.channels > 3:
                counts = counts + (self.load_cell.counts(F, self._rng_adc),)
                counts = counts + (0,) * (self.channels - 4)
            self._counts, self._counts_k = counts, self._k
            return counts

    # -- ground truth, for tests and analysis ----------------------------------------------

    def true_F_h(self, t: float) -> float:
        """The force on the palm sensors (N): what the orchestrator's F_h estimates."""
        with self._lock:
            self._advance(t)
            return self._F_palm

    def true_squeeze(self, t: float) -> float:
        """The participant's own squeeze (N), without the robot's press on the palm."""
        with self._lock:
            self._advance(t)
            return self._squeeze

    def true_F_r(self, t: float) -> float:
        """The robot's force on the hand (N)."""
        with self._lock:
            self._advance(t)
            return self._F_r

    def hand_in(self, t: float) -> bool:
        """Whether the hand is in the robot hand (or on the palm) at ``t``."""
        with self._lock:
            self._advance(t)
            return self._in

    def contact(self, t: float) -> bool:
        """Contact (2.1) with perfect sensors: some FSR carries at least the threshold force."""
        with self._lock:
            self._advance(t)
            prof = self.participant.profile
            share = max(prof.fsr1_share, 1.0 - prof.fsr1_share, prof.fsr3_share)
            return self._F_palm * share >= self.contact_threshold_n

    def handshake_log(self, t: float | None = None) -> list[tuple[float, float]]:
        """(start, end) of the handshakes finished by ``t`` (default: the world's time)."""
        with self._lock:
            if t is not None:
                self._advance(t)
            return self.participant.handshake_log(self._k * self._dt)

    @property
    def saturation_F_h(self) -> float:
        """F_h above which the FSR estimate stops rising, for this participant's placement."""
        return self.fsr.saturation_force(self.participant.profile.fsr1_share)

    # -- wiring ----------------------------------------------------------------------------

    def register(self, name: str) -> str:
        """Make this world reachable as ``qbsim://name`` and ``fsrsim://name``; returns name."""
        registry.register(name, registry.SimRig(self.clock, hand=self, sensors=self))
        return name
