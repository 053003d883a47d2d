"""``handshake run --rig`` on a SoftHand 2 Motors served in its own process (``handshake
emulate qb-hand --device softhand2``), over pty serial links: the run homes the hand, puts
its closure on both motors, and ``x`` sends both motors to 0 within the budget."""

from __future__ import annotations

import struct
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from hardware.qb import codec
from hardware.qb import softhand2_codec as sh2
from hardware.qb.wiretap import read_tap
from tests.conftest import read_line_matching, stop_process
from tests.terminal_drive import (
    OPEN_FRAME,
    PTY_REALTIME,
    Term,
    check_session_files,
    confirm_checklist,
    latency_ms,
    press_x_and_expect_the_abort,
    session_dir,
)

pytestmark = PTY_REALTIME
ROOT = Path(__file__).resolve().parents[1]
PROTOCOL = """\
name: softhand2_run
phases:
  - {kind: calibrate_q0, mode: manual, coarse_step: 500, fine_step: 100, q_limit: 15000}
"""


def pairs(tap: Path) -> list[tuple[int, tuple[int, int]]]:
    """``(monotonic_ns, (ref1, ref2))`` of every SET_INPUTS frame on the wire."""
    return [(ns, struct.unpack(">2h", f[5:9])) for ns, f in read_tap(tap)
            if len(f) == 10 and f[4] == codec.CMD_SET_INPUTS]


@pytest.fixture
def rig2(tmp_path: Path) -> Iterator[tuple[str, str, Path]]:
    tap = tmp_path / "hand.tap"
    hand = subprocess.Popen([sys.executable, "-m", "orchestrator", "emulate", "qb-hand",
                             "--device", "softhand2", "--wiretap", str(tap)],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    board = subprocess.Popen([sys.executable, "-m", "orchestrator", "emulate", "fsr-board"],
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    try:
        yield (read_line_matching(hand.stdout, r"/dev/pts/\d+", 10),
               read_line_matching(board.stdout, r"/dev/pts/\d+", 10), tap)
    finally:
        stop_process(hand)
        stop_process(board)


def test_a_softhand_2_run_homes_closes_both_motors_and_x_opens_both(tmp_path, rig2):
    hand, board, tap = rig2
    rig = tmp_path / "rig.yaml"  # the shipped simulated SoftHand 2 rig, on the ptys below
    rig.write_text((ROOT / "rigs" / "sim-softhand2.yaml").read_text().replace(
        "direction: 0.0", "direction: 0.5"))
    protocol = tmp_path / "protocol.yaml"
    protocol.write_text(PROTOCOL)
    sessions = tmp_path / "sessions"
    term = Term(["handshake", "run", str(protocol), "--rig", str(rig), "--participant", "P01",
                 "--hand", hand, "--sensors", board, "--sessions", str(sessions), "--force"],
                cwd=tmp_path)
    try:
        confirm_checklist(term)
        term.wait_text(r"calibrate_q0 › trial 1/1 › ready")
        term.send("\r")
        term.wait_text(r"manual q=0")
        term.send("]]")  # q_ref 1000: s = 1000/19000, m = 0.5
        term.wait(lambda: any(sum(r) == 1000 and r[0] != r[1] for _, r in pairs(tap)),
                  "closure 1000 on both motors")
        press = press_x_and_expect_the_abort(term)
    finally:
        term.close()
    assert "run aborted: operator pressed x" in term.text
    frames = [f for _, f in read_tap(tap)]
    homing = [f for f in frames if f[4] in (sh2.CMD_SET_SYNERGIES,)]
    assert homing[-1] == sh2.set_synergies(-3000, 0)  # homed before the first reference
    before = [r for ns, r in pairs(tap) if ns < press]
    assert before[-1] == (2250, -1250)  # 1.5 * 1000/2 + 1500, 0.5 * 1000/2 - 1500
    assert latency_ms(tap, press) <= 20.0  # the open frame: both references 0
    assert OPEN_FRAME == sh2.set_inputs(0, 0)
    manifest = check_session_files(session_dir(sessions))
    assert manifest["status"] == "aborted" and manifest["reason"] == "operator pressed x"
    assert manifest["hardware"]["hand_device"]["motors"] == 2
