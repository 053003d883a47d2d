"""Keys that never trap: ``--operator keyboard`` brings the panel and real time by itself
(and is refused without a terminal), ``x`` and Ctrl-C stop a fast dry run too, a pause says
so on the panel with the key that resumes it, the panel keeps the last values after ``x``,
and a terminal smaller than 80x24 gets a warning instead of a clipped panel."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.terminal_drive import (
    PTY_REALTIME,
    Term,
    check_session_files,
    echo_restored,
    journal,
    latency_ms,
    press_x_and_expect_the_abort,
    session_dir,
)

pytestmark = PTY_REALTIME

MANUAL = """\
name: keys_manual
phases:
  - {kind: calibrate_q0, mode: manual, coarse_step: 700, fine_step: 70, q_limit: 15000}
"""
LONG = """\
name: keys_long
phases:
  - {kind: step, levels: [8000, 15000], hold_s: 3.0, repeats: 400, rest_s: 1.0}
"""


def start(tmp_path: Path, protocol: str, *extra: str, size=(24, 80)) -> tuple[Term, Path, Path]:
    path = tmp_path / "protocol.yaml"
    path.write_text(protocol)
    sessions, tap = tmp_path / "sessions", tmp_path / "hand.tap"
    term = Term(["handshake", "dry-run", str(path), "--sessions", str(sessions),
                 "--wiretap", str(tap), *extra], cwd=tmp_path, size=size)
    return term, sessions, tap


def test_keyboard_operator_without_realtime_gets_the_panel_pause_says_so_and_x_stops(tmp_path):
    term, sessions, tap = start(tmp_path, MANUAL, "--operator", "keyboard", "--skip-checklist")
    try:
        term.wait_text(r"calibrate_q0 › trial 1/1 › ready")  # the panel, in real time
        term.send("p")
        mark = len(term.text)
        term.wait_text(r"PAUSED: r resumes", since=mark)
        term.wait_text(r"r\s+resume", since=mark)
        term.send("\r")  # refused while paused, and journaled as such
        term.pump(0.5)
        assert "manual q=" not in term.text
        term.send("r")
        mark = len(term.text)
        term.wait_text(r"Enter\s+start the trial", since=mark)
        term.send("\r")
        term.wait_text(r"manual q=0")
        term.send("]]")
        term.wait_text(r"manual q=1400")
        term.wait_text(r"q_ref\s+1400")  # the panel has the value the last frame must keep
        press = press_x_and_expect_the_abort(term)
    finally:
        term.close()
    assert latency_ms(tap, press) <= 20.0
    # the last frame: ABORTED with the values of the moment, not zeros
    last = term.text[term.text.rindex("q_ref"):]
    assert re.match(r"q_ref\s+1400", last), last[:60]
    assert "ABORTED" in term.text[term.text.rindex("q_ref") - 2000:]
    folder = session_dir(sessions)
    manifest = check_session_files(folder)
    assert manifest["status"] == "aborted" and manifest["reason"] == "operator pressed x"
    assert manifest["mode"] == "dry-run"
    events = [(e["event"], e.get("why")) for e in journal(folder)]
    assert ("start_refused", "paused: r resumes") in events
    assert [e for e, _ in events].index("paused") < [e for e, _ in events].index("unpaused")


def test_keyboard_operator_without_a_terminal_is_refused_with_exit_2(tmp_path):
    path = tmp_path / "protocol.yaml"
    path.write_text(MANUAL)
    done = subprocess.run([sys.executable, "-m", "orchestrator", "dry-run", str(path),
                           "--operator", "keyboard", "--sessions", str(tmp_path / "s")],
                          capture_output=True, text=True, timeout=30, stdin=subprocess.DEVNULL)
    assert done.returncode == 2
    assert done.stderr.strip() == (
        "--operator keyboard needs a terminal to read the keys from (stdin is not one); leave "
        "it out to let the simulated operator press them")
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize(("key", "extra", "code", "budget_ms", "reason"), [
    (b"x", ("--quiet",), 3, 20.0, "operator pressed x"),
    (b"\x03", (), 130, 100.0, "interrupted (Ctrl-C)"),
], ids=["x", "ctrl-c"])
def test_x_and_ctrl_c_stop_a_fast_dry_run_at_the_terminal(tmp_path, key, extra, code,
                                                          budget_ms, reason):
    term, sessions, tap = start(tmp_path, LONG, *extra)
    try:
        term.wait(lambda: tap.exists() and tap.stat().st_size > 20000, "the run under way")
        press = term.press(key)
        assert term.exit_code() == code
        assert echo_restored(term.stty_after_exit())
    finally:
        term.close()
    assert latency_ms(tap, press) <= budget_ms
    manifest = check_session_files(session_dir(sessions))
    assert manifest["status"] == "aborted" and manifest["reason"] == reason
    assert manifest["hand_opened"] is True
    assert len(manifest["completed_trials"]) < 400


def test_a_terminal_smaller_than_80x24_gets_a_warning_and_x_still_stops(tmp_path):
    term, sessions, tap = start(tmp_path, MANUAL, "--operator", "keyboard", "--skip-checklist",
                                size=(20, 60))
    try:
        term.wait_text(r"terminal 60x20: the panel needs 80x24; enlarge the window")
        term.wait_text(r"x = EMERGENCY STOP")
        term.wait_text(r"calibrate_q0 > trial 1/1 > ready")
        press = press_x_and_expect_the_abort(term)
    finally:
        term.close()
    assert latency_ms(tap, press) <= 20.0
    assert check_session_files(session_dir(sessions))["reason"] == "operator pressed x"
