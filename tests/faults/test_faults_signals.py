"""SIGTERM and SIGKILL in the middle of a realtime dry run: SIGTERM takes the emergency path
(hand opened, session aborted with the signal named, every row on disk); SIGKILL leaves files
that parse with at most the last 100 ms missing. ``handshake resume`` finishes both."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.faults.harness import (
    STEP,
    check_contiguous,
    check_files_parse,
    events,
    manifest,
    resume_completes,
    run_clock_t,
)

# wall-clock budgets (20 ms, 100 ms): rerun only after a host stall the probe saw
pytestmark = pytest.mark.stall_guard


def _start(tmp_path: Path, participant: str) -> tuple[subprocess.Popen, Path]:
    protocol = tmp_path / "fault_step.yaml"
    protocol.write_text(STEP)
    sessions = tmp_path / "sessions"
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "dry-run", str(protocol), "--realtime",
         "--participant", participant, "--sessions", str(sessions), "--quiet"],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return proc, sessions


def _wait_for_trial_2(proc: subprocess.Popen, sessions: Path, participant: str) -> Path:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        found = list(sessions.glob(f"{participant}/*/02-step.csv"))
        if found and found[0].stat().st_size > 8000:  # about half a second in
            return found[0].parent
        time.sleep(0.02)
    proc.kill()
    raise AssertionError(f"never reached trial 2: {proc.stderr.read()!r}")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_signal_mid_trial_keeps_the_data_and_resume_completes(tmp_path, signum):
    proc, sessions = _start(tmp_path, "S01")
    session = _wait_for_trial_2(proc, sessions, "S01")
    sent = time.time()
    os.kill(proc.pid, signum)
    code = proc.wait(timeout=20)
    killed_t = run_clock_t(session, sent)
    files = check_files_parse(session, torn_ok=signum == signal.SIGKILL)
    rows = files["02-step.csv"]
    m = manifest(session)
    if signum == signal.SIGTERM:
        assert code == 130
        assert m["status"] == "aborted" and m["reason"] == "interrupted (SIGTERM)"
        assert m["hand_opened"] is True
        ended = events(session, "run_ended")[-1]
        assert ended["reason"] == "interrupted (SIGTERM)"
        # rows until the loop stopped, after the signal
        check_contiguous(rows, 100.0, killed_t, real=True)
    else:
        assert code == -signal.SIGKILL
        assert m["status"] == "running"  # nobody could write the end; resume reads it so
        # all but at most the last 100 ms (+20 ms for the wall-to-run clock mapping)
        check_contiguous(rows, 100.0, killed_t - 0.1 - 0.02, real=True)
    resume_completes(session, interrupted=2)
