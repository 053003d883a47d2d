"""The operator terminal end to end: ``handshake dry-run --realtime`` in a pseudo-terminal.

Each test writes a small protocol, runs the real program in an 80x24 pty, presses keys the way
an operator does, and reads the wire tap of the emulated hand (``--wiretap``): the emergency
stop must put the open command (SET_INPUTS 0) on the wire within 20 ms of the key press.
"""

from __future__ import annotations

import signal
from pathlib import Path

import pandas as pd
import pytest

from tests.terminal_drive import (
    LATENCIES_MS,
    PTY_REALTIME,
    Term,
    check_session_files,
    echo_restored,
    journal,
    last_ref_before,
    latency_ms,
    refs,
    session_dir,
)

pytestmark = PTY_REALTIME

BUDGET_MS = 20.0

CALIBRATE_THEN_STUDY = """\
name: term_keys
phases:
  - {kind: calibrate_q0, mode: manual, coarse_step: 700, fine_step: 70, q_limit: 15000}
  - {kind: user_study, controllers: [C2], repetitions: 1, order: fixed, max_trial_s: 60}
"""

STEP = """\
name: term_step
phases:
  - {kind: step, levels: [8000, 15000], hold_s: 3.0, repeats: 1, rest_s: 0.3}
"""

STUDY = """\
name: term_study
phases:
  - {kind: calibrate_q0, mode: hand_size, hand_size: 3}
  - {kind: user_study, controllers: [C3], repetitions: 1, order: fixed, max_trial_s: 60}
"""


def dry_run(tmp_path: Path, protocol: str, *extra: str) -> tuple[Term, Path, Path]:
    path = tmp_path / "protocol.yaml"
    path.write_text(protocol)
    sessions, tap = tmp_path / "sessions", tmp_path / "hand.tap"
    term = Term(["handshake", "dry-run", str(path), "--realtime", "--sessions", str(sessions),
                 "--wiretap", str(tap), *extra], cwd=tmp_path)
    return term, sessions, tap


@pytest.fixture(scope="module", autouse=True)
def latency_summary():
    """Print every press-to-wire figure of this file and the maximum (run with -s)."""
    yield
    if LATENCIES_MS:
        print("\npress -> open command on the wire:")
        for name, ms in LATENCIES_MS.items():
            print(f"  {name:40s} {ms:6.2f} ms")
        print(f"  {'max':40s} {max(LATENCIES_MS.values()):6.2f} ms (budget {BUDGET_MS:g} ms)")


@pytest.fixture
def terms():
    started: list[Term] = []
    yield started
    for term in started:
        term.close()


def ended_by_x(term: Term, tap: Path, sessions: Path, press_ns: int, name: str,
               reason: str = "operator pressed x", code: int = 3) -> dict:
    """What every emergency stop must leave: the exit code, the hand opened in time, the
    terminal restored, the session aborted with the reason and every file parsing."""
    assert term.exit_code() == code
    words = term.stty_after_exit()
    lat = latency_ms(tap, press_ns)
    LATENCIES_MS[name] = lat
    print(f"\n{name}: press -> open command on the wire {lat:.2f} ms")
    assert lat <= BUDGET_MS
    assert echo_restored(words), words
    folder = session_dir(sessions)
    manifest = check_session_files(folder)
    assert manifest["status"] == "aborted"
    assert manifest["reason"] == reason
    assert manifest["hand_opened"] is True
    assert str(folder) in term.text.replace("\r\n", "").replace("\n", "")  # where the data is
    return manifest


def test_keys_jog_confirm_and_the_questionnaire_corrects_before_confirming(tmp_path, terms):
    term, sessions, tap = dry_run(tmp_path, CALIBRATE_THEN_STUDY, "--operator", "keyboard")
    terms.append(term)
    # the pre-run checklist is asked at the terminal: three Enters (the calibration item
    # follows the q0 phase)
    for n in range(1, 4):
        term.wait_text(rf"\[{n}/3\]")
        term.send("\r")
    # the panel: state path, F_h, the keys that work now
    mark = len(term.text)
    for shown in (r"calibrate_q0 › trial 1/1 › ready", r"F_h\s+0\.0 N", r"q_ref\s+0",
                  r"x\s+EMERGENCY STOP", r"Enter\s+start the trial", r"RUNNING"):
        term.wait_text(shown, since=mark)
    term.send("\r")
    term.wait_text(r"manual q=0")
    mark = len(term.text)
    term.send("]]}")  # the protocol's steps: 700 + 700 + 70
    term.wait_text(r"manual q=1470", since=mark)
    assert "close / open 700" in term.text and "close / open 70" in term.text
    term.send("c")  # no contact was seen at q = 1470: the panel asks for a second c
    term.wait_text(r"no contact seen: c again keeps q0 = 1470")
    term.send("c")
    term.wait_text(r"user_study › trial 1/1 › ready")
    term.wait_text(r"Checklist: Calibration is loaded \(q0 = 1470 from the calibrate_q0 phase")
    term.send("\r")  # confirms the item; the trial has not started
    mark = len(term.text)
    term.wait_text(r"Enter\s+start the trial", since=mark)
    term.send("\r")
    term.wait_text(r"trial 1/1 › C2 › (waiting|handshaking)")
    term.send("e")  # end the trial: the questionnaire
    term.wait_text(r"Q1 \(1/5\)")
    mark = len(term.text)
    term.send("3456")
    term.wait_text(r"Q5 \(5/5\)", since=mark)
    term.send("\x7f")  # Backspace: Q4 again
    term.wait_text(r"Q4 \(4/5\)", since=mark)
    term.send("7²2")  # '²' is no answer: ignored, the run goes on
    term.wait_text(r"Q1=3\s+Q2=4\s+Q3=5\s+Q4=7\s+Q5=2", since=mark)
    term.send("\r")  # Enter confirms while the questionnaire is shown
    assert term.exit_code() == 0
    assert echo_restored(term.stty_after_exit())

    folder = session_dir(sessions)
    manifest = check_session_files(folder)
    assert manifest["status"] == "completed" and manifest["q0"] == 1470
    assert manifest["checklist"]["skipped"] is None
    assert all(item["confirmed_utc"] for item in manifest["checklist"]["items"])
    assert [i["id"] for i in manifest["checklist"]["items"]] == [
        "consent", "emergency_button", "hand_in_place", "calibration"]
    jogs = [e["step"] for e in journal(folder) if e["event"] == "jog"]
    assert jogs == [700, 700, 70]
    responses = pd.read_csv(folder / "responses-user_study.csv")
    assert responses[["Q1", "Q2", "Q3", "Q4", "Q5"]].values.tolist() == [[3, 4, 5, 7, 2]]
    events = [e["event"] for e in journal(folder)]
    assert "trial_start_requested" in events and "questionnaire_answered" in events


def test_x_while_jogging_in_calibrate_q0_opens_the_hand_within_20_ms(tmp_path, terms):
    term, sessions, tap = dry_run(tmp_path, CALIBRATE_THEN_STUDY, "--operator", "keyboard",
                                  "--skip-checklist")
    terms.append(term)
    term.wait_text(r"trial 1/1 › ready")
    term.send("\r")
    term.wait_text(r"manual q=0")
    term.send("]]]")
    term.wait(lambda: any(q == 2100 for _, q in refs(tap)), "q_ref 2100 on the wire")
    term.pump(0.3)
    press = term.press(b"x")
    assert last_ref_before(tap, press) == 2100  # the hand was closed when x came
    manifest = ended_by_x(term, tap, sessions, press, "x while jogging (calibrate_q0)")
    assert manifest["checklist"]["skipped"] == "--skip-checklist (dry run)"


def test_x_during_a_hold_of_a_step_trial_opens_the_hand_within_20_ms(tmp_path, terms):
    term, sessions, tap = dry_run(tmp_path, STEP, "--skip-checklist")
    terms.append(term)
    term.wait_text(r"step › trial 1/1 › hold 1/2 q=8000")
    term.wait(lambda: any(q == 8000 for _, q in refs(tap)), "the hold on the wire")
    term.pump(0.3)
    press = term.press(b"x")
    assert last_ref_before(tap, press) == 8000  # holding, not open
    ended_by_x(term, tap, sessions, press, "x during a hold (step)")


def test_x_during_a_handshake_in_a_user_study_trial_opens_the_hand_within_20_ms(tmp_path,
                                                                             terms):
    term, sessions, tap = dry_run(tmp_path, STUDY, "--skip-checklist")
    terms.append(term)
    term.wait_text(r"trial 1/1 › C3 › (waiting|handshaking)")
    folder = term.wait(lambda: list(sessions.glob("*/*/journal.jsonl")), "the session")[0].parent
    term.wait(lambda: any(e["event"] == "handshake_started" for e in journal(folder)),
              "a handshake", timeout_s=30)
    term.wait_text(r"C3 › handshaking")
    press = term.press(b"x")
    assert last_ref_before(tap, press) > 0
    ended_by_x(term, tap, sessions, press, "x during a handshake (user study)")
    rows = pd.read_csv(folder / "02-user_study-C3.csv")
    assert rows["contact"].iloc[-20:].any()  # the last rows were in contact: a handshake


def test_x_at_a_likert_prompt_opens_the_hand_within_20_ms(tmp_path, terms):
    term, sessions, tap = dry_run(tmp_path, STUDY, "--skip-checklist", "--operator",
                                  "keyboard")
    terms.append(term)
    term.wait_text(r"trial 1/1 › ready")
    term.send("\r")
    term.wait_text(r"user_study › trial 1/1 › ready")
    term.send("\r")
    term.wait_text(r"trial 1/1 › C3 › (waiting|handshaking)")
    term.pump(0.5)
    term.send("e")
    term.wait_text(r"Q1 \(1/5\)")
    term.send("4")
    term.wait_text(r"Q2 \(2/5\)")
    press = term.press(b"x")
    ended_by_x(term, tap, sessions, press, "x at a Likert prompt")
    assert not list(session_dir(sessions).glob("responses*.csv"))  # never confirmed


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_ctrl_c_and_sigterm_open_the_hand_and_exit_130(tmp_path, terms, how):
    term, sessions, tap = dry_run(tmp_path, STEP, "--skip-checklist")
    terms.append(term)
    term.wait_text(r"hold 1/2 q=8000")
    term.wait(lambda: any(q == 8000 for _, q in refs(tap)), "the hold on the wire")
    term.pump(0.3)
    if how == "ctrl-c":
        sent = term.press(b"\x03")  # the pty turns it into SIGINT (ISIG stays on)
        reason = "interrupted (Ctrl-C)"
    else:
        sent = term.signal_program(signal.SIGTERM)
        reason = "interrupted (SIGTERM)"
    assert last_ref_before(tap, sent) == 8000
    ended_by_x(term, tap, sessions, sent, f"{how} during a hold", reason=reason, code=130)
    events = journal(session_dir(sessions))
    assert any(e["event"] == "run_ended" and e["reason"] == reason for e in events)
