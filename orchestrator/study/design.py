"""Counterbalanced controller orders for a within-subject study (pure: no I/O).

Three designs:

- ``williams`` (the default): a Williams design, the balanced Latin square that also balances
  first-order carry-over. For ``n`` controllers the first row is ``0, 1, n-1, 2, n-2, 3, ...``
  and row ``i`` adds ``i`` to every entry (mod ``n``). With ``n`` even these ``n`` rows are the
  design; with ``n`` odd the ``n`` mirrored rows follow them, ``2n`` rows in all. Over one pass
  through the rows every controller stands in every position equally often, and every ordered
  pair of neighbouring controllers occurs equally often (once for even ``n``, twice for odd).
- ``latin``: the cyclic Latin square, row ``i`` = ``i, i+1, ..., i+n-1`` (mod ``n``):
  positions balanced, carry-over not.
- ``shuffled``: no design; each participant gets the order the protocol's own ``order`` rule
  draws from a seed derived from their id, as a single session does (``schedule.study_order``).

The rule for assigning rows (``williams``, ``latin``): participant ``k`` (0-based, roster
order) takes row ``(k + r) mod L`` for block ``r`` (repetition ``r``, 0-based) of a design with
``L`` rows. So with ``N`` a multiple of ``L`` participants, every block on its own is balanced,
and the later blocks of a participant are the further rows of the same design.

``seed`` relabels the controllers before the rows are built (a random permutation of the
names; relabelling keeps both balance properties); without it the protocol's listed order is
symbol 0, 1, ...
"""

from __future__ import annotations

import hashlib
from collections import Counter
from collections.abc import Sequence

import numpy as np

from orchestrator.core.seeds import schedule_seed as participant_seed
from orchestrator.spec.draws import study_order

DESIGNS = ("williams", "latin", "shuffled")


def williams_rows(n: int) -> list[list[int]]:
    """The rows of a Williams design for ``n`` treatments (``n`` rows, ``2n`` when odd)."""
    if n < 1:
        raise ValueError("a design needs at least one treatment")
    first = [0]
    low, high = 1, n - 1
    for j in range(1, n):
        if j % 2:
            first.append(low)
            low += 1
        else:
            first.append(high)
            high -= 1
    rows = [[(x + i) % n for x in first] for i in range(n)]
    if n % 2:
        rows += [row[::-1] for row in rows]
    return rows


def latin_rows(n: int) -> list[list[int]]:
    """The rows of the cyclic Latin square of order ``n``."""
    if n < 1:
        raise ValueError("a design needs at least one treatment")
    return [[(i + j) % n for j in range(n)] for i in range(n)]


def design_rows(design: str, n: int) -> list[list[int]]:
    """The rows of ``williams`` or ``latin`` for ``n`` treatments."""
    if design == "williams":
        return williams_rows(n)
    if design == "latin":
        return latin_rows(n)
    raise ValueError(f"design {design!r} has no rows; allowed: williams, latin")


def balance_warning(design: str, n_controllers: int, n_participants: int) -> str | None:
    """Why ``n_participants`` leave a ``williams`` or ``latin`` design unbalanced (not a
    multiple of its rows), with the number that balances it; None when balanced."""
    if design not in ("williams", "latin") or n_controllers < 2:
        return None
    rows = len(design_rows(design, n_controllers))
    if n_participants % rows == 0:
        return None
    more = rows - n_participants % rows
    return (f"a {design} design for {n_controllers} controllers has {rows} rows: it is "
            f"balanced for position{' and carry-over' if design == 'williams' else ''} only "
            f"with a multiple of {rows} participants; {n_participants} leave it unbalanced "
            f"({n_participants + more} would balance it: add {more})")


def relabel(controllers: Sequence[str], seed: int | None) -> list[str]:
    """The controllers as design symbols 0, 1, ...: as listed, or permuted by ``seed``."""
    names = list(controllers)
    if seed is None:
        return names
    rng = np.random.default_rng(seed)
    return [names[i] for i in rng.permutation(len(names))]


def participant_orders(
    design: str,
    controllers: Sequence[str],
    repetitions: int,
    participants: Sequence[str],
    *,
    seed: int | None = None,
    phase_order: str = "blocks",
    phase_seed: int | None = None,
) -> dict[str, list[str]]:
    """participant id -> the controller names in run order (``repetitions`` blocks).

    ``phase_order`` and ``phase_seed`` are the protocol's user-study ``order`` and ``seed``,
    used by ``shuffled`` exactly as a single session would use them (``--seed`` replaces the
    base seed)."""
    if design not in DESIGNS:
        raise ValueError(f"unknown design {design!r}; allowed: {', '.join(DESIGNS)}")
    if design == "shuffled":
        base = seed if seed is not None else (phase_seed or 0)
        return {p: study_order(controllers, repetitions, phase_order, participant_seed(base, p))
                for p in participants}
    symbols = relabel(controllers, seed)
    rows = design_rows(design, len(symbols))
    out: dict[str, list[str]] = {}
    for k, p in enumerate(participants):
        out[p] = [symbols[x] for r in range(repetitions) for x in rows[(k + r) % len(rows)]]
    return out


def order_sha256(participant: str, order: Sequence[str]) -> str:
    """The hash that freezes one participant's order (id and names, so a swap shows)."""
    return hashlib.sha256(f"{participant}:{','.join(order)}".encode()).hexdigest()


def position_counts(orders: Sequence[Sequence[str]], block: int) -> Counter[tuple[int, str]]:
    """(position in the block, controller) -> how many orders have it there."""
    counts: Counter[tuple[int, str]] = Counter()
    for order in orders:
        part = order[block * block_len(orders): (block + 1) * block_len(orders)]
        counts.update(enumerate(part))
    return counts


def neighbour_counts(orders: Sequence[Sequence[str]], block: int) -> Counter[tuple[str, str]]:
    """(controller, the one right after it) -> count, within one block of every order."""
    counts: Counter[tuple[str, str]] = Counter()
    n = block_len(orders)
    for order in orders:
        part = list(order[block * n: (block + 1) * n])
        counts.update(zip(part, part[1:], strict=False))
    return counts


def block_len(orders: Sequence[Sequence[str]]) -> int:
    """The number of distinct controllers in the orders (one block's length)."""
    return len({c for order in orders for c in order})
