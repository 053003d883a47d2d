"""The simulated population: draws a ``ParticipantProfile`` per participant id from the
parameters in ``protocols/simulation/population.yaml`` (docs/simulation.md justifies them).

Pure and seeded: the same id and study seed always give the same person. Attributes named
under ``stratified`` take their quantile from a low-discrepancy (Kronecker) sequence over the
participant's number -- the digits ending the id -- offset by the study seed, so P01..P15 of
one study spread over the population like a balanced sample; every other attribute, and every
participant without a number, is drawn from a random stream keyed by id and seed.

``draws="independent"`` drops the stratification: every attribute of every participant comes
from that random stream, as a real recruitment samples people. Dry runs keep the stratified
default (one representative cohort, and their data must not change); ``handshake study
power`` uses independent draws, since stratifying suppresses the study-to-study variance
that power is about (docs/simulation.md).
"""

from __future__ import annotations

import math
import random
import re
from collections.abc import Mapping
from statistics import NormalDist
from typing import Any

from orchestrator.core.seeds import sim_participant_seed
from orchestrator.simulation.participant import ParticipantProfile
from orchestrator.simulation.population_file import DEFAULT_PATH, PopulationError, load

__all__ = ["DEFAULT_PATH", "DRAWS", "PopulationError", "draw", "draw_study", "load",
           "participant_number", "profile_seed"]

_NUMBER = re.compile(r"(\d+)$")
_UNIT = NormalDist()
#: how a study's participants are drawn: balanced over their numbers, or each on its own
DRAWS = ("stratified", "independent")


def participant_number(participant_id: str) -> int | None:
    """The number ending the id (``P07`` -> 7), or None."""
    m = _NUMBER.search(participant_id)
    return int(m.group(1)) if m else None


def profile_seed(participant_id: str, study_seed: int) -> int:
    """The participant's own seed (their random streams): stable for an id, changed by the
    study seed — the one derivation of ``orchestrator/core/seeds.py``."""
    return sim_participant_seed(participant_id, study_seed)


# Steps of the low-discrepancy sequences, one per stratified attribute: the golden ratio's
# fractional part (the best-spread sequence in one dimension), then those of sqrt(prime)
# (badly approximable numbers, well spread too, and unrelated to each other).
_STEPS = ((math.sqrt(5.0) - 1.0) / 2.0, *(math.sqrt(p) % 1.0 for p in (2, 3, 5, 7, 11, 13, 17,
                                                                      19, 23)))


class _Quantiles:
    """Where each attribute of one participant falls in the population, in (0, 1)."""

    def __init__(self, participant_id: str, study_seed: int, stratified: list[str]) -> None:
        self._rng = random.Random(f"population:{study_seed}:{participant_id}")
        self._strata: dict[str, float] = {}
        k = participant_number(participant_id)
        if k is not None and stratified:
            offsets = random.Random(f"population-offsets:{study_seed}")
            if len(stratified) > len(_STEPS):
                raise PopulationError(f"at most {len(_STEPS)} stratified attributes")
            for name, alpha in zip(stratified, _STEPS, strict=False):
                self._strata[name] = (offsets.random() + k * alpha) % 1.0

    def u(self, name: str) -> float:
        """The attribute's quantile: stratified when listed, else a fresh random draw (the
        draw happens either way, so listing an attribute changes no other attribute)."""
        free = self._rng.random()
        u = self._strata.get(name, free)
        return min(max(u, 1e-6), 1.0 - 1e-6)


def _value(spec: Any, u: float, name: str) -> float:
    """The ``u`` quantile of a distribution spec (a bare number is a constant)."""
    if isinstance(spec, int | float):
        return float(spec)
    if not isinstance(spec, Mapping):
        raise PopulationError(f"{name}: expected a number or a distribution, got {spec!r}")
    if "median" in spec:
        x = float(spec["median"]) * math.exp(float(spec["sigma"]) * _UNIT.inv_cdf(u))
    elif "mean" in spec:
        x = float(spec["mean"]) + float(spec["sd"]) * _UNIT.inv_cdf(u)
    elif "low" in spec:
        x = float(spec["low"]) + (float(spec["high"]) - float(spec["low"])) * u
    else:
        raise PopulationError(f"{name}: a distribution needs mean/sd, median/sigma or low/high")
    return min(float(spec.get("max", math.inf)), max(float(spec.get("min", -math.inf)), x))


def draw(participant_id: str, study_seed: int = 0,
         population: Mapping[str, Any] | None = None,
         draws: str = "stratified") -> ParticipantProfile:
    """The simulated participant ``participant_id`` of the study seeded ``study_seed``;
    ``draws`` is one of ``DRAWS`` (see the module's docstring)."""
    if draws not in DRAWS:
        raise PopulationError(f"draws {draws!r}: expected one of {', '.join(DRAWS)}")
    pop = population if population is not None else load()
    strat = list(pop.get("stratified") or []) if draws == "stratified" else []
    q = _Quantiles(participant_id, study_seed, strat)
    hand, grip, fl = pop["hand"], pop["grip"], pop["fluctuation"]
    rh, de, palm, lk = pop["rhythm"], pop["delay"], pop["palm"], pop["likert"]

    def v(section: Mapping[str, Any], key: str) -> float:
        return _value(section[key], q.u(key), key)

    q0s = {int(k): int(val) for k, val in hand["q0_by_hand_size"].items()}
    sizes = sorted(q0s)
    weights = list(hand.get("hand_size_weights") or [1] * len(sizes))
    u = q.u("hand_size") * sum(weights)
    hand_size = sizes[-1]
    for size, wgt in zip(sizes, weights, strict=True):
        if u < wgt:
            hand_size = size
            break
        u -= wgt
    u_scale = q.u("force_scale")
    scale = _value(grip["force_scale"], u_scale, "force_scale")
    # stronger participants follow more (the thesis's SD grows from C2 to C3, 6.1.1)
    fw = grip["follow_weight"]
    rho = float(fw.get("correlation_with_force_scale", 0.0))
    z = rho * _UNIT.inv_cdf(u_scale) + math.sqrt(1 - rho * rho) * _UNIT.inv_cdf(
        q.u("follow_weight"))
    w_h = _value(fw, _UNIT.cdf(z), "follow_weight")
    mg = grip["max_grip_n"]
    max_grip = min(float(mg["max"]), max(float(mg["min"]),
                                         float(mg["per_scale"]) * scale ** float(mg["exponent"])))
    return ParticipantProfile(
        participant_id=participant_id,
        seed=profile_seed(participant_id, study_seed),
        hand_size=hand_size,
        q0=q0s[hand_size],
        force_scale=scale,
        F_int=float(grip["F_int_n"]),
        grip_cv=float(grip["grip_cv"]),
        w_h=w_h,
        anticipation=v(grip, "anticipation"),
        mirror_gain=v(grip, "mirror_gain"),
        max_grip_n=max_grip,
        grip_knee=float(grip["knee"]),
        mirror_max_n=float(grip["mirror_max_n"]),
        mirror_knee=float(grip["mirror_knee"]),
        reaction_s=v(grip, "reaction_s"),
        grip_tau_s=v(grip, "grip_tau_s"),
        tremor_rel=v(fl, "tremor_rel"),
        tremor_tau_s=float(fl["tremor_tau_s"]),
        drift_rel=v(fl, "drift_rel"),
        drift_tau_s=float(fl["drift_tau_s"]),
        fatigue_per_min=v(fl, "fatigue_per_min"),
        fatigue_floor=float(fl["fatigue_floor"]),
        handshake_mean_s=v(rh, "handshake_mean_s"),
        handshake_cv=float(rh["handshake_cv"]),
        gap_mean_s=v(rh, "gap_mean_s"),
        gap_cv=float(rh["gap_cv"]),
        handshakes_per_trial=v(rh, "handshakes_per_trial"),
        handshakes_per_trial_sd=float(rh["per_trial_sd"]),
        preferred_delay_s=v(de, "preferred_delay_s"),
        delay_jnd_s=v(de, "delay_jnd_s"),
        delay_judge_s=float(de["delay_judge_s"]),
        fsr1_share=v(palm, "fsr1_share"),
        fsr3_share=v(palm, "fsr3_share"),
        grasp_range_n=tuple(float(x) for x in palm["grasp_range_n"]),  # type: ignore[arg-type]
        likert_offset=_value({"mean": 0.0, "sd": float(lk["bias_sd"])}, q.u("likert_bias"),
                             "bias_sd"),
        likert_question_offsets=tuple(
            _value({"mean": 0.0, "sd": float(lk["question_sd"])}, q.u(f"likert_q{i}"),
                   "question_sd") for i in range(5)),
        likert_taste_sd=float(lk["taste_sd"]),
        likert_noise_sd=float(lk["noise_sd"]),
        likert_discrimination=v(lk, "discrimination"),
        likert_means=tuple((str(c), tuple(float(x) for x in m))
                           for c, m in lk["means"].items()),
    )


def draw_study(participants: list[str], study_seed: int,
               population: Mapping[str, Any] | None = None,
               draws: str = "stratified") -> list[ParticipantProfile]:
    """Every participant of one study."""
    return [draw(p, study_seed, population, draws) for p in participants]
