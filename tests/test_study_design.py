"""The counterbalancing designs: a Williams design balances positions and neighbouring pairs
in every block; latin balances positions; shuffled is a single session's own order."""

from __future__ import annotations

from collections import Counter

import pytest

from orchestrator.protocol import parse_text
from orchestrator.protocol.schedule import build_schedule
from orchestrator.study.design import (
    latin_rows,
    neighbour_counts,
    participant_orders,
    position_counts,
    williams_rows,
)
from tests.study_helpers import MINI


def _ids(n: int) -> list[str]:
    return [f"P{i:02d}" for i in range(1, n + 1)]


@pytest.mark.parametrize(("k", "n", "each"), [(5, 10, 2), (4, 8, 2)])
@pytest.mark.parametrize("seed", [None, 3])
def test_williams_every_position_and_every_neighbour_pair_equally_often(k, n, each, seed):
    controllers = [f"C{i}" for i in range(1, k + 1)]
    orders = list(participant_orders("williams", controllers, 3, _ids(n), seed=seed).values())
    assert all(len(o) == 3 * k and Counter(o) == Counter(controllers * 3) for o in orders)
    for block in range(3):  # the later blocks use further rows of the same design
        positions = position_counts(orders, block)
        assert len(positions) == k * k and set(positions.values()) == {each}
        pairs = neighbour_counts(orders, block)
        assert len(pairs) == k * (k - 1) and set(pairs.values()) == {each}
        assert all(a != b for a, b in pairs)


def test_williams_rows_even_and_odd():
    assert williams_rows(4) == [[0, 1, 3, 2], [1, 2, 0, 3], [2, 3, 1, 0], [3, 0, 2, 1]]
    rows = williams_rows(5)
    assert len(rows) == 10 and rows[5] == rows[0][::-1]


def test_the_first_block_cycles_through_the_rows_in_roster_order():
    orders = participant_orders("williams", ["A", "B", "C", "D", "E"], 1, _ids(12))
    firsts = [tuple(o) for o in orders.values()]
    assert firsts[:10] == [tuple("ABCDE"[x] for x in row) for row in williams_rows(5)]
    assert firsts[10:] == firsts[:2]


def test_latin_balances_positions_but_not_pairs():
    orders = list(participant_orders("latin", ["A", "B", "C", "D"], 1, _ids(8)).values())
    assert set(position_counts(orders, 0).values()) == {2}
    assert latin_rows(3) == [[0, 1, 2], [1, 2, 0], [2, 0, 1]]
    assert set(neighbour_counts(orders, 0).values()) != {2}


def test_shuffled_is_the_order_a_single_session_would_draw():
    protocol = parse_text(MINI)
    phase = protocol.phases[1]
    orders = participant_orders("shuffled", phase.controllers, phase.repetitions,
                                ["P01", "P02"], phase_order=phase.order, phase_seed=phase.seed)
    for pid, order in orders.items():
        plans = build_schedule(protocol, pid).trials
        assert order == [t.controller for t in plans if t.kind == "user_study"]


def test_a_frozen_order_replaces_the_drawn_order_and_nothing_else():
    protocol = parse_text(MINI)
    plain = build_schedule(protocol, "P01")
    forced = build_schedule(protocol, "P01", controller_order=["C3", "C2", "C1"])
    assert [t.controller for t in forced.trials[1:]] == ["C3", "C2", "C1"]
    assert forced.trials[0] == plain.trials[0] and len(forced.trials) == len(plain.trials)
    assert [t.repetition for t in forced.trials[1:]] == [1, 1, 1]
