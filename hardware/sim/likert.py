"""How a simulated participant answers the Likert questions of the user study (docs/model.md).

The base means per controller are set so a study of 15 simulated participants shows the
thesis's pattern (ch. 6.1.2): C4 above C2 on Q1-Q3, C5 above C2 on Q3, C3 above C2 on Q5,
nothing on Q4. Where the thesis reports a mean it is used as is; the others are placed in
between so no further difference stands out. A participant adds a general leniency, a
per-question offset, a per-controller taste (drawn from a hash of participant and controller,
so it is stable whatever order the trials come in) and per-answer noise.

Pure: standard library only.
"""

from __future__ import annotations

import random
from collections.abc import Mapping

QUESTIONS = ("Q1", "Q2", "Q3", "Q4", "Q5")
LIKERT_MIN, LIKERT_MAX = 1, 7

# Mean answer per controller, Q1..Q5. Thesis values: Q1 C2 3.98, C4 5.11; Q2 C2 3.62, C4 4.93;
# Q3 C2 3.36, C4 5.18, C5 4.76; Q5 C2 3.09, C3 4.98. The rest: our placement.
BASE_MEANS: Mapping[str, tuple[float, float, float, float, float]] = {
    "C1": (4.5, 4.4, 4.4, 3.8, 3.7),
    "C2": (3.98, 3.62, 3.36, 4.0, 3.09),
    "C3": (4.4, 4.0, 4.1, 4.2, 4.98),
    "C4": (5.11, 4.93, 5.18, 4.0, 4.1),
    "C5": (4.8, 4.5, 4.76, 4.1, 4.4),
    "P": (4.2, 4.0, 4.3, 4.0, 3.9),
}
# A controller we know nothing about gets the mean of the thesis's five on each question.
NEUTRAL_MEANS = tuple(
    sum(BASE_MEANS[c][i] for c in ("C1", "C2", "C3", "C4", "C5")) / 5 for i in range(5)
)


def base_means(controller: str | None) -> tuple[float, ...]:
    """The population's mean answers Q1..Q5 for ``controller`` (neutral when unknown)."""
    return BASE_MEANS.get(controller or "", NEUTRAL_MEANS)


def taste(seed: int, participant_id: str, controller: str | None, sd: float) -> tuple[float, ...]:
    """This participant's lasting liking of ``controller`` per question (same on every call)."""
    rng = random.Random(f"likert-taste:{seed}:{participant_id}:{controller}")
    return tuple(rng.gauss(0.0, sd) for _ in QUESTIONS)


def answer(mean: float, noise_sd: float, rng: random.Random) -> int:
    """One answer: ``mean`` plus noise, rounded and kept on the 1..7 scale."""
    value = round(mean + rng.gauss(0.0, noise_sd))
    return min(LIKERT_MAX, max(LIKERT_MIN, value))
