"""bench/latency.py runs end to end through the pty emulators and leaves no process behind."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = [sys.executable, str(ROOT / "bench" / "latency.py")]


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


def _gone(pids: list[int], within_s: float = 5.0) -> bool:
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        if not any(Path(f"/proc/{p}").exists() for p in pids):
            return True
        time.sleep(0.05)
    return False


@pytest.mark.slow
def test_short_run_prints_the_figures_the_ratio_and_a_verdict():
    proc = subprocess.run(
        BENCH + ["--samples", "150", "--loop-seconds", "0.2"],
        capture_output=True, text=True, timeout=60, cwd=ROOT,
    )  # fmt: skip
    assert proc.returncode in (0, 1), proc.stderr  # PASS or FAIL, never a crash
    out = proc.stdout
    assert re.search(r"sample host_time -> SET_INPUTS written\s+[\d.]+ us\s+[\d.]+ us", out), out
    assert re.search(r"bare pty round trip .*\s+[\d.]+ us", out), out
    assert re.search(r"ratio latency / bare pty round trip\s+[\d.]+ x", out), out
    assert "machine load:" in out
    verdict = re.search(r"against the 2 ms target: (PASS|FAIL)", out)
    assert verdict and (verdict.group(1) == "PASS") == (proc.returncode == 0)
    assert "the hand emulator holds" in out and "MISMATCH" not in out


@pytest.mark.slow
def test_ctrl_c_stops_both_emulators():
    proc = subprocess.Popen(
        BENCH + ["--samples", "100000"], cwd=ROOT, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as in a terminal
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().startswith("latency bench:")  # both devices connected
        kids = _children(proc.pid)
        assert len(kids) == 2
        os.kill(proc.pid, signal.SIGINT)
        proc.wait(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130
    assert _gone(kids)


@pytest.mark.slow
def test_a_killed_bench_takes_its_emulators_with_it():
    proc = subprocess.Popen(
        BENCH + ["--samples", "100000"], cwd=ROOT, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().startswith("latency bench:")
        kids = _children(proc.pid)
        assert len(kids) == 2
    finally:
        proc.kill()  # no finally block runs: only PR_SET_PDEATHSIG can clean up
        proc.wait()
    assert _gone(kids)
