"""The participant-information prompt of ``handshake run`` at the terminal, on emulated devices
served on pseudo-terminals: ``x`` and Ctrl-C work there as on every screen, and Ctrl-D ends
it; each leaves with one line, no session folder, and no port ever opened (the prompt comes
before any port opens; the test reads the program's open files while it waits)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.terminal_drive import PTY_REALTIME, Term, echo_restored

pytestmark = PTY_REALTIME

PROTOCOL = """\
name: info_run
participant_info:
  - {id: handedness, label: Handedness, choices: [left, right, both]}
  - {id: hand_length_cm, label: Hand length (cm), min: 12, max: 25}
phases:
  - {kind: calibrate_q0, mode: manual, coarse_step: 500, fine_step: 100, q_limit: 15000}
"""
DOCTOR = ["--force"]  # this shared, loaded VM fails the doctor's timer check at random


def open_files(pid: int) -> set[str]:
    """What process ``pid`` holds open (the targets of /proc/PID/fd)."""
    fd_dir = Path(f"/proc/{pid}/fd")
    out = set()
    for fd in os.listdir(fd_dir):
        try:
            out.add(os.readlink(fd_dir / fd))
        except OSError:  # closed meanwhile
            continue
    return out


@pytest.mark.parametrize("answers, key, code, line", [
    ("", b"x\r", 3, "not started: x pressed at the participant information; nothing was "
                    "started"),
    ("right\r", b"x\r", 3, "not started: x pressed at the participant information; nothing "
                           "was started"),
    ("", b"\x03", 130, "not started: interrupted (Ctrl-C) at the participant information; "
                       "nothing was started"),
    ("right\r", b"\x04", 2, "not started: the participant information ended (Ctrl-D) at "
                            "hand_length_cm; give it with --info hand_length_cm=VALUE"),
], ids=["x-first-field", "x-second-field", "ctrl-c", "ctrl-d"])
def test_x_ctrl_c_and_ctrl_d_at_the_participant_information_leave_with_one_line(
    tmp_path, pty_rig, answers, key, code, line
):
    hand, board, tap = pty_rig
    protocol = tmp_path / "protocol.yaml"
    protocol.write_text(PROTOCOL)
    sessions = tmp_path / "sessions"
    term = Term(["handshake", "run", str(protocol), "--participant", "P01", "--hand", hand,
                 "--sensors", board, "--sessions", str(sessions), *DOCTOR], cwd=tmp_path)
    try:
        term.wait_text(r"Handedness \[left / right / both\]: ")
        if answers:
            term.send(answers)
            term.wait_text(r"Hand length \(cm\): ")
        held = open_files(term.program_pid())
        assert hand not in held and board not in held  # no port is open at the prompt
        term.press(key)
        assert term.exit_code() == code
        assert echo_restored(term.stty_after_exit())
    finally:
        term.close()
    assert line in term.text and "Traceback" not in term.text
    after = term.text[term.text.rindex(line):]
    assert after.splitlines()[1].startswith("EXIT="), after  # the one line, then the shell
    assert not sessions.exists() or not list(sessions.glob("*/*"))
    assert not tap.exists() or tap.stat().st_size == 0  # not one frame reached the hand
