"""``study next`` on the rig path at the terminal, over the emulated SoftHand and FSR board
served on ptys (``handshake emulate``): a checklist item refused with ``n`` or ``x`` stops
before the hand is activated, keeps no folder, and leaves the participant "not started" for
the next ``study next`` (it said "missing data: session folder deleted" and skipped them)."""

from __future__ import annotations

import pytest

from tests.study_helpers import journal, make_study, status
from tests.terminal_drive import PTY_REALTIME, Term, echo_restored, never_activated

pytestmark = PTY_REALTIME
# this shared, loaded VM fails the doctor's timer check, which is not under test here
DOCTOR = ["--force"]


@pytest.mark.parametrize(("key", "code", "why"), [("n", 1, "not confirmed"),
                                                  ("x", 3, "x pressed")])
def test_a_checklist_refused_at_the_terminal_leaves_the_participant_not_started(
        tmp_path, capsys, pty_rig, key, code, why):
    hand, board, tap = pty_rig
    folder, _ = make_study(tmp_path, 2)
    term = Term(["handshake", "study", "next", str(folder), "--hand", hand, "--sensors", board,
                 *DOCTOR], cwd=tmp_path)
    try:
        term.wait_text(r"\[1/3\] Participant's informed consent")
        term.send("y")
        term.wait_text(r"\[2/3\] Hardware emergency button")
        term.press(key.encode())
        assert term.exit_code() == code
        assert echo_restored(term.stty_after_exit())
    finally:
        term.close()
    assert (f"checklist item 'Hardware emergency button is within reach and was tested just "
            f"now' {why}; the hand was not activated; no session folder was kept") in term.text
    never_activated(tap)
    assert not list((folder / "sessions").glob("*/*"))
    st = status(folder, capsys)
    assert [p["status"] for p in st["participants"]] == ["not started", "not started"]
    assert st["next"].startswith("next: run P01:")
    ended = [e for e in journal(folder) if e["event"] == "session_ended"]
    assert [(e["participant"], e["status"], e["folder_kept"]) for e in ended] == [
        ("P01", "not started", False)]
