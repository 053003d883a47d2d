"""How a simulated participant answers the Likert questions of the user study (docs/model.md).

The population's mean answer per controller and question (``protocols/simulation/
population.yaml``, ``likert.means``) is what a study should *observe* after rounding to the
1..7 scale; :func:`latent_mean` finds the unrounded mean that gives it (the scale's ends clip
the answers, which pulls observed means towards the middle). One answer is

    round(g_q + k * (latent_cq - g_q) + bias + bias_q + taste_cq + noise), kept in 1..7

with ``g_q`` the question's mean over the controllers, ``k`` the participant's
discrimination (how far apart the controllers feel to them), a general leniency, a
per-question offset, a lasting per-controller taste (from a hash of participant and
controller, so it is stable whatever order the trials come in) and per-answer noise.
"""

from __future__ import annotations

import functools
import random
from collections.abc import Mapping, Sequence
from statistics import NormalDist

from scipy.optimize import brentq

QUESTIONS = ("Q1", "Q2", "Q3", "Q4", "Q5")
LIKERT_MIN, LIKERT_MAX = 1, 7

THESIS_CONTROLLERS = ("C1", "C2", "C3", "C4", "C5")


def neutral_means(table: Mapping[str, Sequence[float]]) -> tuple[float, ...]:
    """A controller we know nothing about: the mean of the thesis's five on each question."""
    names = [c for c in THESIS_CONTROLLERS if c in table] or list(table)
    return tuple(sum(table[c][i] for c in names) / len(names) for i in range(len(QUESTIONS)))


def base_means(controller: str | None,
               table: Mapping[str, Sequence[float]]) -> tuple[float, ...]:
    """The population's observed mean answers Q1..Q5 for ``controller`` (neutral if unknown)."""
    if controller in table:
        return tuple(table[controller])  # type: ignore[index]
    return neutral_means(table)


def expected_answer(latent: float, sd: float) -> float:
    """The mean of ``round(latent + sd * Z)`` kept in 1..7 (Z standard normal)."""
    if sd <= 0:
        return float(min(LIKERT_MAX, max(LIKERT_MIN, round(latent))))
    dist = NormalDist(latent, sd)
    total = float(LIKERT_MIN)
    for k in range(LIKERT_MIN, LIKERT_MAX):  # E = 1 + sum_k P(answer > k)
        total += 1.0 - dist.cdf(k + 0.5)
    return total


@functools.lru_cache(maxsize=4096)
def latent_mean(observed: float, sd: float) -> float:
    """The unrounded mean whose rounded, clipped answers average ``observed``."""
    lo, hi = LIKERT_MIN + 1e-6, LIKERT_MAX - 1e-6
    target = min(hi, max(lo, observed))
    return brentq(lambda m: expected_answer(m, sd) - target, -10.0, 18.0, xtol=1e-9)


def taste(seed: int, participant_id: str, controller: str | None, sd: float) -> tuple[float, ...]:
    """This participant's lasting liking of ``controller`` per question (same on every call)."""
    rng = random.Random(f"likert-taste:{seed}:{participant_id}:{controller}")
    return tuple(rng.gauss(0.0, sd) for _ in QUESTIONS)


def answer(mean: float, noise_sd: float, rng: random.Random) -> int:
    """One answer: ``mean`` plus noise, rounded and kept on the 1..7 scale."""
    value = round(mean + rng.gauss(0.0, noise_sd))
    return min(LIKERT_MAX, max(LIKERT_MIN, value))
