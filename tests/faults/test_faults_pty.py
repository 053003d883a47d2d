"""Port-vanish faults on the real-rig path: ``handshake run`` against ``handshake emulate``
devices on pseudo-terminals, driven by keys through a terminal (pexpect), the emulator killed
mid-trial so its pty disappears as a pulled USB cable does. Then ``handshake resume`` on fresh
emulators finishes the same schedule."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pexpect
import pytest

from tests.conftest import read_line_matching, stop_process
from tests.faults.harness import (
    check_contiguous,
    check_files_parse,
    digests,
    events,
    manifest,
    run_clock_t,
)

PROTOCOL = """\
name: pty_step
phases:
  - {kind: step, levels: [8000, 15000], hold_s: 0.5, repeats: 2, rest_s: 0.2}
"""
HANDSHAKE = [sys.executable, "-m", "orchestrator"]
# a shared VM's hypervisor stalls fail the doctor's timer check at random (1-10 ms now and
# then); the check is tested in test_doctor_checks.py, the port vanishing here
DOCTOR = ["--force"]


def _emulator(device: str) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([*HANDSHAKE, "emulate", device], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
    return proc, read_line_matching(proc.stdout, r"/dev/pts/\d+", 10.0)


def _run(args: list[str]) -> pexpect.spawn:
    child = pexpect.spawn(HANDSHAKE[0], [*HANDSHAKE[1:], *args], encoding="utf-8",
                          timeout=30, dimensions=(40, 120), env={**os.environ, "TERM": "dumb"})
    for _ in range(4):  # the pre-run checklist: Enter confirms each item
        child.expect(r"Enter (to confirm|= yes)")
        child.send("\r")
    return child


def _press_enter_until_exit(child: pexpect.spawn, seconds: float,
                            until=lambda: False) -> None:
    end = time.monotonic() + seconds
    while child.isalive() and time.monotonic() < end and not until():
        child.send("\r")  # starts a trial that waits in ready; ignored while one runs
        try:
            child.expect(pexpect.EOF, timeout=0.3)
        except pexpect.TIMEOUT:
            pass


@pytest.fixture
def rig(tmp_path):
    started: list[subprocess.Popen] = []

    def emulator(device: str) -> tuple[subprocess.Popen, str]:
        proc, path = _emulator(device)
        started.append(proc)
        return proc, path

    yield emulator
    for proc in started:
        stop_process(proc)


@pytest.mark.parametrize("device", ["qb-hand", "fsr-board"])
def test_port_vanishing_on_the_real_rig_path_aborts_keeps_the_data_and_resumes(
    tmp_path: Path, rig, device: str
) -> None:
    protocol = tmp_path / "pty_step.yaml"
    protocol.write_text(PROTOCOL)
    sessions = tmp_path / "sessions"
    hand_proc, hand = rig("qb-hand")
    board_proc, board = rig("fsr-board")
    child = _run(["run", str(protocol), "--participant", "V01", "--sessions", str(sessions),
                  "--hand", hand, "--sensors", board, *DOCTOR])

    def well_into_trial_1() -> bool:
        found = list(sessions.glob("V01/*/01-step.csv"))
        return bool(found) and found[0].stat().st_size > 3000

    _press_enter_until_exit(child, 20, well_into_trial_1)
    assert well_into_trial_1(), child.before
    victim = hand_proc if device == "qb-hand" else board_proc
    victim.send_signal(signal.SIGKILL)  # its pty vanishes under the open port
    victim.wait(5)
    killed, killed_wall = time.monotonic(), time.time()
    child.expect(pexpect.EOF, timeout=20)
    child.close()
    assert child.exitstatus == 1
    session = next(sessions.glob("V01/*"))
    m = manifest(session)
    assert m["status"] == "aborted"
    name = "SoftHand" if device == "qb-hand" else "FSR board"
    assert name in m["reason"] and ("went away" in m["reason"] or "lost" in m["reason"]), (
        m["reason"])
    files = check_files_parse(session)
    rows = files["01-step.csv"]
    # every tick up to the fault is on disk (50 ms: the journal's utc stamps are wall time)
    check_contiguous(rows, 100.0, run_clock_t(session, killed_wall) - 0.05, real=True)
    if device == "qb-hand":
        assert events(session, "open_failed") and events(session, "reconnect_failed")
        assert time.monotonic() - killed < 15
    else:
        assert m["hand_opened"] is True

    # resume on fresh emulators (the old pty is gone): the same schedule, trial 1 redone
    before = digests(session)
    if device == "qb-hand":
        hand_proc, hand = rig("qb-hand")
    else:
        board_proc, board = rig("fsr-board")
    child = _run(["resume", str(session), "--hand", hand, "--sensors", board, *DOCTOR])
    _press_enter_until_exit(child, 30)
    child.expect(pexpect.EOF, timeout=10)
    child.close()
    assert child.exitstatus == 0, child.before
    after = manifest(session)
    assert after["status"] == "completed" and after["schedule"] == m["schedule"]
    assert sorted(after["completed_trials"]) == [1, 2]
    assert digests(session)["01-step-interrupted-1.csv"] == before["01-step.csv"]
