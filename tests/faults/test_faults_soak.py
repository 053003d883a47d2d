"""Soak, reduced: a 1 kHz session on the virtual clock through the production stack keeps every
row (rows on disk == rows the writers logged, ``t`` steps by exactly 1 ms) and its memory
bounded. bench/soak.py runs the full 2 hours."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MINUTES = 1.0 if os.environ.get("HANDSHAKE_CI_SCALE") == "ci" else 2.0


def _bench():
    spec = importlib.util.spec_from_file_location("bench_soak", ROOT / "bench" / "soak.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("bench_soak", module)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_a_long_1khz_session_keeps_every_row_and_memory_bounded(tmp_path):
    soak = _bench()
    r = soak.soak(MINUTES / 60, tmp_path)
    assert r.status == "completed"
    assert r.rows_on_disk == r.logged and r.missing_ticks == 0
    assert r.logged >= MINUTES * 60 * 1000 - 1000  # the hold: all but the rests
    grown = r.rss_mb[-1][1] - r.rss_mb[1][1]
    assert grown < 25, f"RSS grew {grown:.1f} MB in {MINUTES} simulated minutes"


def test_the_loop_lateness_record_stays_bounded_on_a_long_run(tmp_path, monkeypatch):
    from orchestrator.control import loop

    soak = _bench()
    monkeypatch.setattr(loop, "MAX_LATENESS_SAMPLES", 512)
    r = soak.soak(8 / 3600, tmp_path)  # 8 simulated seconds: 9000 ticks at 1 kHz
    assert r.ticks > 8000
    assert r.lateness_kept < 512 and r.lateness_stride >= 16
    assert r.rows_on_disk == r.logged and r.missing_ticks == 0
