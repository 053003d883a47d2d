"""The pre-run checklist of ``handshake run`` at the terminal, on emulated devices served on
pseudo-terminals (``handshake emulate``) — the real ``run`` path, real serial transports.

Refusing an item stops before the hand is activated or sent any reference (the wire tap of the
emulated hand shows only the connect-time queries); confirming all four stores each with its
time in the manifest and the run starts; ``--skip-checklist`` is a dry-run option only.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from hardware.qb.wiretap import read_tap
from tests.terminal_drive import (
    CMD_ACTIVATE,
    CMD_SET_INPUTS,
    PTY_REALTIME,
    Term,
    check_session_files,
    confirm_checklist,
    echo_restored,
    emulated_rig,
    last_ref_before,
    latency_ms,
    nudge_manual_q0,
    press_x_and_expect_the_abort,
    refs,
    session_dir,
)

pytestmark = PTY_REALTIME

PROTOCOL = """\
name: checklist_run
phases:
  - {kind: calibrate_q0, mode: manual, coarse_step: 500, fine_step: 100, q_limit: 15000}
"""
# this shared, loaded VM fails the doctor's timer check, which is not under test here
DOCTOR = ["--force"]
ITEMS = ["consent", "emergency_button", "hand_in_place", "calibration"]


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[tuple[str, str, Path]]:
    """A SoftHand (with a wire tap) and an FSR board, each served on its own pty."""
    with emulated_rig(tmp_path) as ports:
        yield ports


def run_term(tmp_path: Path, hand: str, board: str) -> tuple[Term, Path]:
    protocol = tmp_path / "protocol.yaml"
    protocol.write_text(PROTOCOL)
    sessions = tmp_path / "sessions"
    term = Term(["handshake", "run", str(protocol), "--participant", "P01", "--hand", hand,
                 "--sensors", board, "--sessions", str(sessions), *DOCTOR], cwd=tmp_path)
    return term, sessions


def never_activated(tap: Path) -> None:
    """The devices answered (connect-time queries on the wire), and the hand was never
    switched on nor sent a reference."""
    frames = [frame for _, frame in read_tap(tap)]
    assert frames, "the run connected (the devices answer) before asking"
    commands = {frame[4] for frame in frames if len(frame) > 4}
    assert CMD_SET_INPUTS not in commands  # no reference was ever sent
    assert not any(f[4] == CMD_ACTIVATE and f[5] & 1 for f in frames if len(f) > 5)


def test_refusing_an_item_with_n_stops_before_the_hand_is_activated_and_keeps_no_folder(
    tmp_path, rig
):
    hand, board, tap = rig
    term, sessions = run_term(tmp_path, hand, board)
    try:
        term.wait_text(r"\[1/3\] Participant's informed consent")
        term.send("\r")
        term.wait_text(r"\[2/3\] Hardware emergency button")
        term.send("y")  # one key, no Enter
        term.wait_text(r"\[3/3\] Participant's hand is in place")
        term.send("n")
        assert term.exit_code() == 1
        assert echo_restored(term.stty_after_exit())
    finally:
        term.close()
    assert ("not started: checklist item 'Participant's hand is in place inside the robot "
            "hand' not confirmed; the hand was not activated; no session folder was kept"
            ) in term.text
    assert not list(sessions.glob("*/*"))  # nothing was recorded, so nothing is left
    never_activated(tap)


def test_x_at_the_checklist_stops_on_the_key_press_with_exit_3(tmp_path, rig):
    hand, board, tap = rig
    term, sessions = run_term(tmp_path, hand, board)
    try:
        term.wait_text(r"\[1/3\] Participant's informed consent")
        term.send("y")
        term.wait_text(r"\[2/3\]")
        term.press(b"x")  # no Enter after it
        assert term.exit_code() == 3
        assert echo_restored(term.stty_after_exit())
    finally:
        term.close()
    assert "checklist item 'Hardware emergency button is within reach and was tested just now'" \
        " x pressed; the hand was not activated" in term.text
    assert not list(sessions.glob("*/*"))
    never_activated(tap)


def test_ctrl_c_at_the_checklist_exits_130_and_keeps_no_folder(tmp_path, rig):
    hand, board, tap = rig
    term, sessions = run_term(tmp_path, hand, board)
    try:
        term.wait_text(r"\[1/3\] Participant's informed consent")
        term.press(b"\x03")
        assert term.exit_code() == 130
        assert echo_restored(term.stty_after_exit())
    finally:
        term.close()
    assert "interrupted (Ctrl-C); the hand was not activated; no session folder was kept" in (
        term.text)
    assert not list(sessions.glob("*/*"))
    never_activated(tap)


def test_the_calibration_item_is_asked_after_the_q0_phase_before_the_next_trial(tmp_path,
                                                                                 rig):
    hand, board, tap = rig
    protocol = tmp_path / "protocol.yaml"
    protocol.write_text(PROTOCOL + "  - {kind: step, levels: [3000], hold_s: 2.0, repeats: 1, "
                        "rest_s: 0.2}\n")
    sessions = tmp_path / "sessions"
    term = Term(["handshake", "run", str(protocol), "--participant", "P01", "--hand", hand,
                 "--sensors", board, "--sessions", str(sessions), *DOCTOR], cwd=tmp_path)
    try:
        confirm_checklist(term)
        term.wait_text(r"calibrate_q0 › trial 1/1 › ready")
        assert "Calibration is loaded" not in term.text  # not before q0 exists
        term.send("\r")
        term.wait_text(r"manual q=0")
        term.send("]]")
        term.wait_text(r"manual q=1000")
        term.send("c")
        term.wait_text(r"no contact seen: c again keeps q0 = 1000")  # the emulated FSRs read 0
        term.send("c")
        term.wait_text(r"step › trial 1/1 › ready")
        term.wait_text(r"Checklist: Calibration is loaded \(q0 = 1000 from the calibrate_q0 "
                       r"phase")
        term.send("\r")  # the confirmation: the trial does not start on it
        term.pump(0.5)
        assert not any(q == 3000 for _, q in refs(tap))
        mark = len(term.text)
        term.wait_text(r"Enter\s+start the trial", since=mark)
        term.send("\r")
        term.wait(lambda: any(q == 3000 for _, q in refs(tap)), "the step on the wire")
        press = term.press(b"x")
        assert term.exit_code() == 3
    finally:
        term.close()
    assert latency_ms(tap, press) <= 20.0
    manifest = check_session_files(session_dir(sessions))
    assert manifest["reason"] == "operator pressed x"
    items = {i["id"]: i["confirmed_utc"] for i in manifest["checklist"]["items"]}
    assert all(items.values())
    assert items["calibration"] > items["hand_in_place"]  # confirmed later, after q0


def test_confirmed_checklist_is_in_the_manifest_and_x_then_stops_the_real_run(tmp_path, rig):
    hand, board, tap = rig
    term, sessions = run_term(tmp_path, hand, board)
    try:
        confirm_checklist(term, "\ryY")  # Enter, y and Y each confirm
        nudge_manual_q0(term, tap)
        term.pump(0.3)
        press = press_x_and_expect_the_abort(term)
    finally:
        term.close()
    assert last_ref_before(tap, press) == 1000
    lat = latency_ms(tap, press)
    print(f"\nx in handshake run over a pty serial link: press -> wire {lat:.2f} ms")
    assert lat <= 20.0
    manifest = check_session_files(session_dir(sessions))
    assert manifest["status"] == "aborted" and manifest["reason"] == "operator pressed x"
    items = manifest["checklist"]["items"]
    assert [i["id"] for i in items] == ITEMS and all(i["confirmed_utc"] for i in items[:3])
    assert items[3]["confirmed_utc"] is None  # asked after q0, and this protocol ends there
    assert manifest["checklist"]["skipped"] is None


def test_handshake_run_has_no_skip_checklist_option(tmp_path):
    protocol = tmp_path / "protocol.yaml"
    protocol.write_text(PROTOCOL)
    done = subprocess.run([sys.executable, "-m", "orchestrator", "run", str(protocol),
                           "--participant", "P01", "--skip-checklist",
                           "--sessions", str(tmp_path / "s")],
                          capture_output=True, text=True, timeout=30, stdin=subprocess.DEVNULL)
    assert done.returncode == 2
    assert "unrecognized arguments: --skip-checklist" in done.stderr
    assert not (tmp_path / "s").exists()  # refused before any session was made


def test_a_dry_run_without_a_terminal_records_the_checklist_as_skipped(tmp_path):
    protocol = tmp_path / "protocol.yaml"
    protocol.write_text(PROTOCOL)
    done = subprocess.run([sys.executable, "-m", "orchestrator", "dry-run", str(protocol),
                           "--quiet", "--sessions", str(tmp_path / "s")],
                          capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr
    folder = Path(done.stdout.strip().splitlines()[-1])
    checklist = json.loads((folder / "manifest.json").read_text())["checklist"]
    assert checklist["skipped"] == "dry run: confirmed by the simulated operator"
    assert [i["id"] for i in checklist["items"]] == ITEMS
