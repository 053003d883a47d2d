"""The guardian end to end: ``handshake run`` at a terminal against ``handshake emulate
qb-hand --wiretap`` and ``handshake emulate fsr-board`` in their own processes, mid-handshake
in the first user-study trial (q_ref > 5000 on the wire), then:

- SIGKILL of the run: the guardian puts the open command on the wire within its bound + 20 ms;
- SIGSTOP for 2 s, then SIGCONT: the guardian opens within its bound + 20 ms, and the run,
  back, trips through the x path ("frozen for N ms; the guardian opened the hand");
- the guardian killed: the run trips at once (open on the wire within 20 ms).

Each case then checks the manifest, the journal's last event, and that ``handshake resume``
completes the session.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

from hardware.guardian_record import CAUSE_DIED, CAUSE_SILENT, read_guardian_record
from tests.guardian_drive import CLOSED, emulators, start_run, to_mid_handshake
from tests.terminal_drive import PTY_REALTIME, Term, journal, last_ref_before, latency_ms

pytestmark = PTY_REALTIME

BOUND_MS = 150.0  # safety.guardian_timeout_s, the default
SIGNAL_MS = 20.0


def manifest(folder: Path) -> dict:
    return json.loads((folder / "manifest.json").read_text())


def answer_checklist(term: Term) -> None:
    """Confirm every item the checklist asks, however many."""
    first = term.wait_text(r"\[1/(\d+)\]")
    items = int(first.group(1))
    term.send("y")
    for n in range(2, items + 1):
        term.wait_text(rf"\[{n}/{items}\]")
        term.send("y")


def resume_completes(tmp_path: Path, folder: Path, hand: str, board: str) -> dict:
    """``handshake resume`` at the terminal: the trial again, ended with e, answered."""
    term = Term(["handshake", "resume", str(folder), "--hand", hand, "--sensors", board,
                 "--force"], cwd=tmp_path, timeout_s=60)
    try:
        answer_checklist(term)
        mark = len(term.text)
        term.wait_text(r"Checklist: Calibration is loaded", since=mark)
        term.send("\r")  # the item asked before the next trial: confirmed, nothing starts
        term.wait_text(r"Enter\s+start the trial", since=len(term.text))
        term.send("\r")
        term.wait_text(r"C3 › (waiting|handshaking)")
        term.pump(0.5)
        term.send("e")
        term.wait_text(r"Q1 \(1/5\)")
        term.send("44444")
        term.wait_text(r"Q5=4")
        term.send("\r")
        assert term.exit_code() == 0
    finally:
        term.close()
    m = manifest(folder)
    assert m["status"] == "completed"
    return m


def guardian_pid(folder: Path) -> int:
    started = [e for e in journal(folder) if e["event"] == "guardian_started"]
    assert started, "the run journals its guardian before the hand is activated"
    return int(started[-1]["pid"])


def test_sigkill_of_the_run_the_guardian_opens_the_hand_and_records_it(tmp_path):
    with emulators(tmp_path) as (hand, board, tap):
        term, sessions = start_run(tmp_path, hand, board)
        try:
            folder = to_mid_handshake(term, sessions, tap)
            pid = term.program_pid()
            t_kill = time.monotonic_ns()
            os.kill(pid, signal.SIGKILL)
            assert term.exit_code() == 137
        finally:
            term.close()
        assert last_ref_before(tap, t_kill) > CLOSED
        # the guardian's last word: the journal line after its burst of open commands
        term.wait(lambda: journal(folder)[-1]["event"] == "guardian_opened",
                  "the guardian's journal line", 5.0)
        lat = latency_ms(tap, t_kill)
        print(f"\nSIGKILL -> open on the wire {lat:.1f} ms (bound {BOUND_MS:g} + 20 ms)")
        assert lat <= BOUND_MS + 20.0
        record = read_guardian_record(folder)
        assert record is not None and record["cause"] == CAUSE_DIED
        assert record["main_pid"] == pid and record["opens_sent"] >= 2
        m = manifest(folder)
        assert m["status"] == "aborted" and m["reason"].startswith(f"the program died (pid {pid})")
        assert m["guardian"]["cause"] == CAUSE_DIED
        last = journal(folder)[-1]
        assert last["event"] == "guardian_opened" and last["source"] == "safety"
        after = resume_completes(tmp_path, folder, hand, board)
        # the resume found the end the guardian wrote (the journal's own "resumed" line is
        # the resume path's to correct: it reads the status after setting it to resuming)
        assert after["resumes"][-1]["previous_status"] == "aborted"
        assert after["resumes"][-1]["previous_reason"] == m["reason"]


def test_a_frozen_run_is_opened_by_the_guardian_and_trips_when_it_comes_back(tmp_path):
    with emulators(tmp_path) as (hand, board, tap):
        term, sessions = start_run(tmp_path, hand, board)
        try:
            folder = to_mid_handshake(term, sessions, tap)
            pid = term.program_pid()
            t_stop = time.monotonic_ns()
            os.kill(pid, signal.SIGSTOP)
            time.sleep(2.0)
            opened_while_frozen = latency_ms(tap, t_stop)
            os.kill(pid, signal.SIGCONT)
            assert term.exit_code() == 1
        finally:
            term.close()
        assert last_ref_before(tap, t_stop) > CLOSED
        print(f"\nSIGSTOP -> open on the wire {opened_while_frozen:.1f} ms "
              f"(bound {BOUND_MS:g} + 20 ms)")
        assert opened_while_frozen <= BOUND_MS + 20.0
        record = read_guardian_record(folder)
        assert record is not None and record["cause"] == CAUSE_SILENT
        assert BOUND_MS <= record["silence_ms"] <= BOUND_MS + 20.0
        m = manifest(folder)
        assert m["status"] == "aborted" and m["hand_opened"] is True
        assert m["guardian"]["cause"] == CAUSE_SILENT  # the record, read back by the run
        frozen_ms = int(m["reason"].split()[2])
        assert m["reason"] == f"frozen for {frozen_ms} ms; the guardian opened the hand"
        assert 1900 <= frozen_ms <= 4000
        events = journal(folder)
        assert events[-1]["event"] == "run_ended" and events[-1]["reason"] == m["reason"]
        assert any(e["event"] == "guardian_opened" for e in events)  # the x path's own event
        resume_completes(tmp_path, folder, hand, board)


def test_when_the_guardian_dies_the_run_trips_at_once(tmp_path):
    with emulators(tmp_path) as (hand, board, tap):
        term, sessions = start_run(tmp_path, hand, board)
        try:
            folder = to_mid_handshake(term, sessions, tap)
            t_kill = time.monotonic_ns()
            os.kill(guardian_pid(folder), signal.SIGKILL)
            assert term.exit_code() == 1
        finally:
            term.close()
        assert last_ref_before(tap, t_kill) > CLOSED
        lat = latency_ms(tap, t_kill)
        print(f"\nguardian killed -> open on the wire {lat:.1f} ms (budget {SIGNAL_MS:g} ms)")
        assert lat <= SIGNAL_MS
        m = manifest(folder)
        assert m["status"] == "aborted"
        assert m["reason"] == ("the guardian process ended (killed by SIGKILL); a run is never "
                               "left unguarded")
        events = journal(folder)
        assert events[-1]["event"] == "run_ended"
        assert any(e["event"] == "guardian_lost" for e in events)
        assert read_guardian_record(folder) is None  # it never acted
        resume_completes(tmp_path, folder, hand, board)

