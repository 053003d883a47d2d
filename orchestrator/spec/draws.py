"""Seeded draws (pure): the pseudorandom trial's levels and the user study's controller order.

The same seed gives the same draw on every machine (numpy's PCG64 through
``default_rng``); the schedule stores the result, so a resumed session never draws again.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def pseudorandom_levels(count: int, q_min: int, q_max: int, seed: int) -> list[int]:
    """``count`` distinct integer levels in ``[q_min, q_max]``, in the order ``seed`` gives."""
    if not q_min <= q_max:
        raise ValueError(f"q_min {q_min} is above q_max {q_max}")
    if not 0 < count <= q_max - q_min + 1:
        raise ValueError(f"cannot draw {count} distinct levels from {q_min}..{q_max}")
    rng = np.random.default_rng(seed)
    return [int(q) for q in rng.choice(np.arange(q_min, q_max + 1), size=count, replace=False)]


def study_order(
    controllers: Sequence[str], repetitions: int, order: str, seed: int | None
) -> list[str]:
    """The user-study trial order: ``blocks`` (each repetition a shuffled block of all the
    controllers, the thesis's design), ``shuffled`` (all trials shuffled together) or
    ``fixed`` (the listed order, repeated)."""
    names = list(controllers)
    if order == "fixed":
        return names * repetitions
    if seed is None:
        raise ValueError(f"order {order!r} needs a seed")
    rng = np.random.default_rng(seed)
    if order == "blocks":
        return [str(c) for _ in range(repetitions) for c in rng.permutation(names)]
    if order == "shuffled":
        return [str(c) for c in rng.permutation(names * repetitions)]
    raise ValueError(f"unknown order {order!r}; allowed: blocks, shuffled, fixed")
