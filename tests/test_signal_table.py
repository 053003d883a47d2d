"""Which signal does what during a run (orchestrator.operator.signals), the one-owner locks
of a session and of the ports, and how a resume reads the previous end; quick, in-process.
The end-to-end cases at the terminal are in tests/test_terminal_ways_out.py."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from hardware import exclusive
from orchestrator.core.exit_codes import ExitCode
from orchestrator.operator import signals
from orchestrator.recording.resume_state import UNKNOWN, previous_end
from orchestrator.recording.session_lock import LOCK_NAME, SessionBusyError, SessionLock

ROOT = Path(__file__).resolve().parent.parent
# default action "ignore" or "continue": the only ones a run may leave alone
HARMLESS = {"SIGCHLD", "SIGCONT", "SIGURG", "SIGWINCH"}


def test_every_signal_that_would_end_or_stop_the_process_has_a_rule():
    names = {signals.signal_name(int(s)) for s in signal.valid_signals()} - HARMLESS
    ruled = {r.name for r in signals.rules()}
    assert names - ruled == {"SIGKILL", "SIGSTOP"}  # uncatchable: the guardian's
    by_name = {r.name: r for r in signals.rules()}
    for name in ("SIGHUP", "SIGINT", "SIGTERM", "SIGQUIT", "SIGTSTP", "SIGUSR1", "SIGUSR2",
                 "SIGALRM", "SIGPWR", "SIGXCPU", "SIGRTMIN", "SIGRTMAX"):
        assert by_name[name].action == signals.EMERGENCY, name
    for name in ("SIGPIPE", "SIGTTIN", "SIGTTOU"):
        assert by_name[name].action == signals.IGNORED, name
    for name in ("SIGSEGV", "SIGBUS", "SIGABRT"):
        assert by_name[name].action == signals.FAULT, name


def test_each_emergency_signal_exits_with_128_plus_its_number_except_the_documented_ones():
    for rule in signals.rules():
        if rule.action != signals.EMERGENCY:
            continue
        expected = 130 if rule.name in ("SIGINT", "SIGTERM") else 128 + rule.signum
        assert int(signals.exit_code_for(rule.reason)) == expected, rule
    assert signals.exit_code_for("terminal lost (keys: end of input)") == ExitCode.TERMINAL_LOST
    assert signals.exit_code_for("operator pressed x") == ExitCode.EMERGENCY


def test_docs_safety_lists_every_signal_with_what_it_does():
    text = (ROOT / "docs" / "safety.md").read_text()
    table = text[text.index("### Signals"):]
    for rule in signals.rules():
        name = "SIGRTMIN..SIGRTMAX" if rule.name.startswith("SIGRT") else rule.name
        assert f"`{name}`" in table, name


@pytest.mark.skipif(sys.platform != "linux", reason="POSIX signals")
def test_a_signal_calls_the_emergency_from_its_own_thread_and_the_handlers_come_back():
    calls: list[tuple[str, str, str]] = []
    got = threading.Event()

    def emergency(reason: str, source: str) -> None:
        calls.append((reason, source, threading.current_thread().name))
        got.set()

    before = signal.getsignal(signal.SIGUSR2)
    with signals.signals_to_emergency(emergency) as received:
        assert signal.getsignal(signal.SIGTTIN) == signal.SIG_IGN
        sent = time.monotonic()
        os.kill(os.getpid(), signal.SIGUSR2)
        assert got.wait(2.0)
        took = time.monotonic() - sent
    assert calls == [("signal SIGUSR2", "operator", "signal-watch")]
    assert received == [signal.SIGUSR2]
    assert signal.getsignal(signal.SIGUSR2) == before
    assert took < 1.0


def test_sigcont_calls_the_continue_listeners():
    woke = threading.Event()
    signals.add_continue_listener(woke.set)
    try:
        with signals.signals_to_emergency(lambda reason, source: None):
            os.kill(os.getpid(), signal.SIGCONT)
            assert woke.wait(2.0)
    finally:
        signals.remove_continue_listener(woke.set)


HOLD = r"""
import sys, time
from orchestrator.recording.session_lock import SessionLock
SessionLock.take(sys.argv[1]).record()
print("held", flush=True)
sys.stdin.read()
"""


def test_a_live_session_is_refused_naming_its_owner_and_a_dead_ones_lock_is_taken_over(
        tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path)], env=env,
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        with pytest.raises(SessionBusyError) as refused:
            SessionLock.take(tmp_path)
        assert f"in use by handshake pid {holder.pid} on " in str(refused.value)
    finally:
        holder.kill()  # dies without its clean end: the file stays, its flock goes
        holder.wait()
    assert (tmp_path / LOCK_NAME).exists()
    lock = SessionLock.take(tmp_path)
    assert lock.stale is not None and lock.stale["pid"] == holder.pid
    lock.release()  # refused before its record (e.g. too little space): the file stays as is
    assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == holder.pid
    lock = SessionLock.take(tmp_path)
    lock.record()
    lock.release()
    assert not (tmp_path / LOCK_NAME).exists()  # a clean end leaves no lock behind
    again = SessionLock.take(tmp_path)
    assert again.stale is None
    again.record()
    again.release()


def test_the_previous_end_is_the_manifests_then_the_guardians_then_unknown(tmp_path):
    assert previous_end(tmp_path, {"status": "aborted", "reason": "operator pressed x"}) == (
        "aborted", "operator pressed x")
    assert previous_end(tmp_path, {"status": "running", "reason": None}) == ("running", UNKNOWN)
    assert previous_end(tmp_path, {"status": "resuming", "reason": None})[0] == "running"
    (tmp_path / "guardian.json").write_text(json.dumps({
        "acted": True, "cause": "main process died", "silence_ms": 151.2,
        "opened_at_wall": "2026-01-01T10:00:00.000Z", "opens_sent": 5, "main_pid": 42}))
    assert previous_end(tmp_path, {"status": "running", "reason": None}) == (
        "running", "main process died; the guardian opened the hand after 151 ms of silence "
        "at 2026-01-01T10:00:00.000Z")


@pytest.mark.skipif(sys.platform != "linux", reason="/proc/locks")
def test_a_port_held_by_a_run_names_its_pid(tmp_path):
    import serial

    master, slave = os.openpty()
    path = os.ttyname(slave)
    try:
        ser = serial.serial_for_url(path, **exclusive.open_options(path))
        exclusive.forbid_other_opens(ser)
        assert exclusive.holder(path) == os.getpid()
        with pytest.raises(serial.SerialException) as busy:
            serial.serial_for_url(path, **exclusive.open_options(path))
        error = exclusive.busy_error("SoftHand", path, busy.value)
        assert error is not None and f"in use by pid {os.getpid()}" in str(error)
        ser.close()
        assert exclusive.holder(path) is None
    finally:
        os.close(master)
        os.close(slave)
    assert exclusive.open_options("qbsim://rig") == {}


def test_a_resume_stopped_at_its_checklist_leaves_the_session_aborted_never_resuming(
        tmp_path):
    """A run that died (manifest still ``running``), resumed twice, the first resume never
    getting past its checklist: neither leaves ``resuming``, and each journals the end it
    found."""
    from orchestrator.control.clock import VirtualClock
    from orchestrator.run.launch import prepare_new, prepare_resume

    clock = VirtualClock()
    prepared = prepare_new(ROOT / "protocols" / "step.yaml", "R01", tmp_path, clock,
                           mode="dry-run")
    folder = prepared.session.path
    prepared.session.update_manifest(status="running")  # as a SIGKILL leaves it
    prepared.session.close()
    first = prepare_resume(folder, clock, "dry-run")  # then the checklist is refused/killed
    manifest = json.loads((folder / "manifest.json").read_text())
    assert (manifest["status"], manifest["reason"]) == ("aborted", UNKNOWN)
    first.session.close()
    prepare_resume(folder, clock, "dry-run").session.close()
    resumed = [json.loads(line) for line in (folder / "journal.jsonl").read_text().splitlines()
               if '"resumed"' in line]
    assert [(e["previous_status"], e["previous_reason"]) for e in resumed] == [
        ("running", UNKNOWN), ("aborted", UNKNOWN)]
    assert json.loads((folder / "manifest.json").read_text())["status"] == "aborted"
