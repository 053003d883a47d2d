"""Getting ``handshake run`` mid-handshake against the emulators in their own processes, for
the guardian's tests and bench/guardian.py.

The board emulator reads constant ADC counts (``--counts``): the participant grips from the
first frame, so the first user-study trial (C3, q0 from the hand size) is handshaking with
q_ref above 5000 soon after Enter.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from tests.terminal_drive import Term, confirm_checklist, journal, pty_emulators, refs

STUDY = """\
name: guarded_study
phases:
  - {kind: calibrate_q0, mode: hand_size, hand_size: 3}
  - {kind: user_study, controllers: [C3], repetitions: 1, order: fixed, max_trial_s: 120}
"""
COUNTS = "420,420,420"  # a firm grip on all three FSRs
CLOSED = 5000  # mid-handshake: q_ref above this on the wire


@contextmanager
def emulators(tmp_path: Path) -> Iterator[tuple[str, str, Path]]:
    """``handshake emulate qb-hand --wiretap`` and ``handshake emulate fsr-board --counts``,
    each in its own process: (hand port, board port, tap file). The terminal tests' pair,
    given longer to start: these tests run beside a guardian process and a run at once."""
    with pty_emulators(tmp_path, ("--counts", COUNTS), wait_s=30) as ports:
        yield ports


def start_run(tmp_path: Path, hand: str, board: str, *extra: str) -> tuple[Term, Path]:
    """``handshake run`` at a terminal, checklist confirmed; (terminal, sessions folder)."""
    protocol = tmp_path / "protocol.yaml"
    if not protocol.exists():
        protocol.write_text(STUDY)
    sessions = tmp_path / "sessions"
    term = Term(["handshake", "run", str(protocol), "--participant", "P01", "--hand", hand,
                 "--sensors", board, "--sessions", str(sessions), "--force", *extra],
                cwd=tmp_path, timeout_s=60)
    confirm_checklist(term)
    return term, sessions


def to_mid_handshake(term: Term, sessions: Path, tap: Path) -> Path:
    """Start the q0 trial and the first user-study trial; return once q_ref > CLOSED is on
    the wire and the journal says the handshake started. The session folder."""
    term.wait_text(r"calibrate_q0 › trial 1/1 › ready")
    term.send("\r")
    term.wait_text(r"user_study › trial 1/1 › ready")
    term.wait_text(r"Checklist: Calibration is loaded")
    term.send("\r")  # the late checklist item
    term.wait_text(r"Enter\s+start the trial")
    term.send("\r")
    folder = term.wait(lambda: list(sessions.glob("*/*/journal.jsonl")), "the session")[0].parent
    term.wait(lambda: any(e["event"] == "handshake_started" for e in journal(folder)),
              "a handshake", timeout_s=30)
    term.wait(lambda: any(q > CLOSED for _, q in refs(tap)), f"q_ref > {CLOSED} on the wire")
    term.pump(0.3)
    return folder
