"""The SoftHand 2's host-side multiplicative synergies: one closure onto two motors (pure).

With the motors' position limits ``[l, L]`` (parameter 11, ``l < 0``), a closure ``s`` in
[0, 1] and a direction ``m`` in [-1, 1] give the two motor references::

    q1 = (1 + m) * s * (L + l) / 2 - m * l
    q2 = (1 - m) * s * (L + l) / 2 + m * l

``m = 0`` closes both motors alike; ``m = +1`` or ``-1`` closes the hand with one motor while
the other holds at ``l``. Whatever ``m``, ``q1 + q2 = s * (L + l)``: the run's closure in
ticks is that sum, so it spans ``[0, L + l]`` and the measured closure is the sum of the two
motor positions (docs/protocol-qb.md, "SoftHand 2 Motors").
"""

from __future__ import annotations

import math


def check_direction(m: float) -> float:
    """``m`` if it is a direction in [-1, 1], else ValueError saying the range."""
    m = float(m)
    if not (math.isfinite(m) and -1.0 <= m <= 1.0):
        raise ValueError(f"direction {m!r} is outside [-1, 1] (0 closes both motors alike)")
    return m


def closure_span(inf: int, sup: int) -> int:
    """``L + l``: the closure in ticks at ``s = 1`` (the run's q_max for this hand)."""
    return int(sup) + int(inf)


def motor_references(s: float, m: float, inf: int, sup: int) -> tuple[int, int]:
    """(q1, q2) in wire ticks for closure ``s`` and direction ``m`` (``s`` kept in [0, 1]),
    rounded and kept within ``[inf, sup]``."""
    s = min(max(s, 0.0), 1.0)
    half = s * (sup + inf) / 2.0
    q1 = (1.0 + m) * half - m * inf
    q2 = (1.0 - m) * half + m * inf
    return (min(max(round(q1), inf), sup), min(max(round(q2), inf), sup))


def references_for_ticks(q: int, m: float, inf: int, sup: int) -> tuple[int, int]:
    """(q1, q2) for a closure of ``q`` ticks (``s = q / (L + l)``)."""
    return motor_references(q / closure_span(inf, sup), m, inf, sup)


def closure_ticks(p1: int, p2: int) -> int:
    """The measured closure in ticks from the two motor positions (the inverse map)."""
    return int(p1) + int(p2)
