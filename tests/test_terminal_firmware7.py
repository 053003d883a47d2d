"""``handshake run`` on a SoftHand with 7.x firmware (``handshake emulate qb-hand --firmware
7``), over pty serial links: the run goes as on 6.x, the manifest records the firmware and
the device type, and ``x`` opens the hand within the budget."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.conftest import read_line_matching, stop_process
from tests.terminal_drive import (
    PTY_REALTIME,
    check_session_files,
    confirm_checklist,
    last_ref_before,
    latency_ms,
    nudge_manual_q0,
    press_x_and_expect_the_abort,
    session_dir,
)
from tests.test_terminal_checklist import run_term

pytestmark = PTY_REALTIME


@pytest.fixture
def rig7(tmp_path: Path) -> Iterator[tuple[str, str, Path]]:
    tap = tmp_path / "hand.tap"
    hand = subprocess.Popen([sys.executable, "-m", "orchestrator", "emulate", "qb-hand",
                             "--firmware", "7", "--serial-number", "60010042",
                             "--wiretap", str(tap)], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL)
    board = subprocess.Popen([sys.executable, "-m", "orchestrator", "emulate", "fsr-board"],
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    try:
        yield (read_line_matching(hand.stdout, r"/dev/pts/\d+", 10),
               read_line_matching(board.stdout, r"/dev/pts/\d+", 10), tap)
    finally:
        stop_process(hand)
        stop_process(board)


def test_a_7x_softhand_runs_records_its_firmware_and_x_opens_it(tmp_path, rig7):
    hand, board, tap = rig7
    term, sessions = run_term(tmp_path, hand, board)
    try:
        confirm_checklist(term)  # the calibration item follows the q0 phase
        nudge_manual_q0(term, tap)
        press = press_x_and_expect_the_abort(term)
    finally:
        term.close()
    assert "run aborted: operator pressed x" in term.text
    assert last_ref_before(tap, press) == 1000
    assert latency_ms(tap, press) <= 20.0
    manifest = check_session_files(session_dir(sessions))
    assert manifest["status"] == "aborted" and manifest["reason"] == "operator pressed x"
    assert manifest["hardware"]["hand_device"] == {
        "firmware": "SoftHand-emulator v7.2.8-sim", "firmware_family": "7.x",
        "device_type": "006/001", "device": "SoftHand", "serial_number": "0060010042"}
    assert "S/N 0060010042 (SoftHand)" in manifest["hardware"]["hand"]
