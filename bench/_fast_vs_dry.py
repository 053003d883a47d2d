"""The baseline the population benches measure in their own run: one participant's session of
a protocol as a full dry run (emulated devices, drivers, state machine, session files) against
the same participant on the fast path (the kinds' own handlers, no byte-level devices). The
fast path must stay at least ``TARGET_RATIO`` times faster."""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from orchestrator.protocol import load_protocol
from orchestrator.simulation import population
from orchestrator.simulation.fastsim import FastSession

ROOT = Path(__file__).resolve().parents[1]
TARGET_RATIO = 10.0


def fast_vs_dry(protocol: Path, participant: str = "P01", seed: int = 1) -> tuple[float, float]:
    """Seconds of (the full dry run, the fast path) for ``participant`` with ``seed``."""
    with tempfile.TemporaryDirectory(prefix="fast-vs-dry-") as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "orchestrator", "dry-run", str(protocol),
                        "--participant", participant, "--seed", str(seed), "--sessions", tmp,
                        "--quiet"], check=True, capture_output=True, cwd=ROOT)
        full = time.perf_counter() - t0
    t0 = time.perf_counter()
    FastSession(load_protocol(protocol), population.draw(participant, seed),
                order_seed=seed).run()
    return full, time.perf_counter() - t0


def describe(what: str, full: float, fast: float) -> str:
    """One line: both times and the ratio against the target."""
    ratio = full / fast
    return (f"{what}: full dry run {full:.2f} s, fast path {fast:.2f} s (x{ratio:.1f} faster; "
            f"target x{TARGET_RATIO:.0f}: {'met' if ratio >= TARGET_RATIO else 'MISSED'})")
