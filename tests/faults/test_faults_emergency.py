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
    spec = importlib.util.spec_from_file_location("bench_emergency", ROOT / "bench" /
                                                  "emergency.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("bench_emergency", module)
    spec.loader.exec_module(module)
    return module


def test_fifty_x_presses_in_every_state_open_the_hand_within_20_ms(tmp_path):
    bench = _bench()
    results = bench.measure(50, seed=7, root=tmp_path)
    assert {r.state for r in results} == set(bench.STATES)
    assert {r.condition for r in results} == set(bench.CONDITIONS)
    reached = {r.machine_state.rsplit(".", 1)[-1] for r in results}
    assert {"ready", "running", "questions", "suspended"} <= reached
    late = [r for r in results if r.latency_s is None or r.latency_s > bench.TARGET_S]
    assert not late, late
