"""The handshake rules on hand-made contact patterns: merging, the minimum, the count rule,
the weights and the duration rule, each against numbers worked out by hand."""

from __future__ import annotations

import json

import numpy as np
import pytest

from orchestrator.analysis import handshakes, rules
from orchestrator.analysis.dataset import Trial
from orchestrator.cli import main
from orchestrator.simulation.synthetic import write_session

RATE = 100.0


def _trial(pattern: list[tuple[int, float]], participant: str = "P1",
           controller: str = "C1") -> Trial:
    """(samples, force) runs; force 0 means no contact."""
    F = np.concatenate([np.full(n, f) for n, f in pattern])
    contact = F > 0
    t = np.arange(len(F)) / RATE
    return Trial(None, "session", participant, "user_study", controller, 1, F, contact, RATE,
                 t=t)


# 50 samples at 10 N, a 2-sample gap, 30 at 20 N, a 20-sample gap, 10 at 5 N, a 1-sample
# gap, 3 at 8 N running to the end of the trial (unterminated)
PATTERN = [(5, 0), (50, 10.0), (2, 0), (30, 20.0), (20, 0), (10, 5.0), (1, 0), (3, 8.0)]


def test_nothing_applied_keeps_every_stretch():
    h = rules.apply(handshakes.segment(_trial(PATTERN)),
                    rules.Rules(min_handshake_s=0, merge_gap_s=0))
    assert h.count == 4
    np.testing.assert_allclose(h.durations_s, [0.5, 0.3, 0.1, 0.03])
    np.testing.assert_allclose(h.mean_force_n, [10, 20, 5, 8])


def test_gaps_shorter_than_the_merge_gap_join_stretches_and_the_minimum_drops_the_rest():
    h = rules.apply(handshakes.segment(_trial(PATTERN)),
                    rules.Rules(min_handshake_s=0.2, merge_gap_s=0.05))
    # 50 + gap 2 + 30 = one grip of 0.82 s; 10 + gap 1 + 3 = 0.14 s, under the minimum
    assert h.count == 1 and h.merged == 2 and h.dropped_short == 1
    np.testing.assert_allclose(h.durations_s, [0.82])
    np.testing.assert_allclose(h.mean_force_n, [(50 * 10 + 30 * 20) / 80])
    assert h.n_contact == 80  # the gap samples and the dropped fragment are not contact
    assert h.contact_seconds == pytest.approx(0.8)


def test_count_separators_leaves_out_the_unterminated_stretch_but_not_its_contact():
    r = rules.Rules(count="separators", min_handshake_s=0, merge_gap_s=0,
                    duration="total-over-count", weight="samples")
    h = rules.apply(handshakes.segment(_trial(PATTERN)), r)
    assert h.count == 3 and h.uncounted == 1
    s = rules.summarise([h], r)
    assert s["mean_duration_s"] == pytest.approx((50 + 30 + 10 + 3) / RATE / 3)
    assert s["mean_force_n"] == pytest.approx((500 + 600 + 50 + 24) / 93)


def test_each_weight_gives_its_own_mean():
    a = _trial([(100, 10.0), (10, 0)], "P1")  # P1: one trial, 100 samples at 10 N
    b = _trial([(300, 30.0), (10, 0)], "P2")  # P2: two trials, 300 at 30 N and 100 at 20 N
    c = _trial([(100, 20.0), (10, 0), (100, 20.0), (10, 0)], "P2")
    base = dict(min_handshake_s=0, merge_gap_s=0)
    hs = {w: [rules.apply(handshakes.segment(t), rules.Rules(weight=w, **base))
              for t in (a, b, c)] for w in rules.WEIGHTS}

    def force(w):
        return rules.summarise(hs[w], rules.Rules(weight=w, **base))["mean_force_n"]

    assert force("samples") == pytest.approx((1000 + 9000 + 4000) / 600)
    assert force("handshakes") == pytest.approx((10 + 30 + 20 + 20) / 4)
    assert force("trials") == pytest.approx((10 + 30 + 20) / 3)
    assert force("participants") == pytest.approx((10 + (9000 + 4000) / 500) / 2)
    dur = rules.summarise(hs["participants"], rules.Rules(weight="participants", **base))
    assert dur["mean_duration_s"] == pytest.approx((1.0 + (3.0 + 1.0 + 1.0) / 3) / 2)


def test_weight_and_count_options_reach_the_json_and_the_tables(tmp_path, capsys):
    truths = [write_session(tmp_path / "s", p, 9000.0, seed=i, controllers=("C1", "C2"),
                            repetitions=2, handshakes=(2, 6)) for i, p in enumerate(["P1", "P2"])]
    assert main(["analyze", str(tmp_path / "s"), "--json", "--no-figures", "--weight",
                 "samples", "--min-handshake-s", "0", "--merge-gap-s", "0.03", "--out",
                 str(tmp_path / "o")]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["rules"] == {"count": "stretches", "duration": "per-handshake",
                          "weight": "samples", "min_handshake_s": 0.0, "merge_gap_s": 0.03,
                          "recipe": "default, changed",
                          "weight_means": "every in-contact sample weighs the same"}
    every = [t for tr in truths for t in tr.handshakes.values()]
    assert s["handshakes"]["count"] == sum(t["count"] for t in every)
    assert s["handshakes"]["mean_force_n"] == pytest.approx(
        sum(t["force_sum"] for t in every) / sum(t["n_contact"] for t in every), rel=1e-5)
    rows = (tmp_path / "o" / "tables" / "handshakes_by_controller.csv").read_text()
    assert rows.splitlines()[0].endswith(",weight") and rows.splitlines()[1].endswith(",samples")
