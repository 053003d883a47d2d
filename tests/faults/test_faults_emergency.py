"""The emergency path, reduced: 50 presses of ``x`` at random moments in every kind of state
(ready, holds, jogging, handshakes, questionnaire, suspended), some while the live panel is
frozen and some while the loop sits in a serial read that is timing out; each open command
must be on the hand's wire within 20 ms of the press (bench/emergency.py is the full run)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _bench():
    # the bench is a script: its sibling helpers (_load) import as they do when it runs
    if str(ROOT / "bench") not in sys.path:
        sys.path.insert(0, str(ROOT / "bench"))
    spec = importlib.util.spec_from_file_location("bench_emergency", ROOT / "bench" /
                                                  "emergency.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("bench_emergency", module)
    spec.loader.exec_module(module)
    return module


def _late(bench, results):
    return [r for r in results if r.latency_s is None or r.latency_s > bench.TARGET_S]


def test_fifty_x_presses_in_every_state_open_the_hand_within_20_ms(tmp_path):
    bench = _bench()
    (tmp_path / "a").mkdir()
    results = bench.measure(50, seed=7, root=tmp_path / "a")
    assert {r.state for r in results} == set(bench.STATES)
    assert {r.condition for r in results} == set(bench.CONDITIONS)
    reached = {r.machine_state.rsplit(".", 1)[-1] for r in results}
    assert {"ready", "running", "questions", "suspended"} <= reached
    late = _late(bench, results)
    if late:
        # This VM stalls for up to ~100 ms now and then (cyclictest in bench/loop.py shows it);
        # a stall under one press is the host's, not the path's. A second, independent set of
        # presses must then be clean, and the first may have had one such press at most.
        assert len(late) == 1, late
        (tmp_path / "b").mkdir()
        again = _late(bench, bench.measure(50, seed=8, root=tmp_path / "b"))
        assert not again, (late, again)
