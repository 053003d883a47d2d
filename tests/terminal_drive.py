"""Driving the real ``handshake`` program in a pseudo-terminal, and reading what it left.

``Term`` spawns ``bash -c '<command>; echo EXIT=$?; stty -a'`` in a pty (pexpect), so after the
program exits the same pty reports its settings: a program that left the terminal in cbreak
mode shows ``-echo -icanon`` there. The wire tap of the emulated hand
(``--wiretap``, ``hardware.qb.wiretap``) stamps every frame with ``time.monotonic_ns()``, the
same clock ``press()`` reads just before it writes a key to the pty master.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pandas as pd
import pexpect
import pytest

from hardware.qb.wiretap import read_tap
from tests.conftest import read_line_matching, stop_process

# The marks of every terminal test: Linux ptys and CLOCK_MONOTONIC, and wall-clock budgets
# (20 ms, 100 ms) on a VM that stalls now and then: rerun only after a stall its probe saw.
PTY_REALTIME = [pytest.mark.skipif(sys.platform != "linux", reason="pty and CLOCK_MONOTONIC"),
                pytest.mark.stall_guard]

OPEN_FRAME = bytes.fromhex("3A 3A 01 06 82 00 00 00 00 82")  # SET_INPUTS(0, 0)
CMD_ACTIVATE, CMD_SET_INPUTS = 0x80, 0x82
THESIS_COLUMNS = ["FSR1", "FSR2", "FSR3", "q_output", "q_ref"]
_ANSI = re.compile(r"\x1b\[[0-9;?]*[ -/]*[@-~]|\x1b[()][0-9A-Za-z]|\x1b[=>78]")

LATENCIES_MS: dict[str, float] = {}  # test name -> press-to-wire latency, for the summary


def refs(tap: Path) -> list[tuple[int, int]]:
    """``(monotonic_ns, q_ref)`` of every SET_INPUTS frame on the wire."""
    out = []
    for ns, frame in read_tap(tap):
        if len(frame) == 10 and frame[4] == CMD_SET_INPUTS:
            out.append((ns, struct.unpack(">h", frame[5:7])[0]))
    return out


@contextmanager
def pty_emulators(tmp_path: Path, board_args: tuple[str, ...] = (), wait_s: float = 10.0
                  ) -> Iterator[tuple[str, str, Path]]:
    """A SoftHand (with a wire tap) and an FSR board (``board_args``: e.g. ``--counts``),
    each served on its own pty: (hand port, board port, tap file); each must print its port
    within ``wait_s``."""
    tap = tmp_path / "hand.tap"
    hand = subprocess.Popen([sys.executable, "-m", "orchestrator", "emulate", "qb-hand",
                             "--wiretap", str(tap)], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL)
    board = subprocess.Popen([sys.executable, "-m", "orchestrator", "emulate", "fsr-board",
                              *board_args], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    try:
        hand_port = read_line_matching(hand.stdout, r"/dev/pts/\d+", wait_s)
        board_port = read_line_matching(board.stdout, r"/dev/pts/\d+", wait_s)
        yield hand_port, board_port, tap
    finally:
        stop_process(hand)
        stop_process(board)


class Term:
    """One run of a command in an 80x24 pseudo-terminal."""

    def __init__(self, command: list[str], cwd: Path, timeout_s: float = 30.0,
                 size: tuple[int, int] = (24, 80)) -> None:
        line = shlex.join(command) + "; echo EXIT=$?; stty -a"
        rows, cols = size
        env = {**os.environ, "TERM": "xterm-256color", "COLUMNS": str(cols), "LINES": str(rows)}
        env.pop("NO_COLOR", None)
        self.child = pexpect.spawn("bash", ["-c", line], cwd=str(cwd), env=env,
                                   dimensions=size, encoding="utf-8",
                                   codec_errors="replace", timeout=timeout_s)
        self.raw = ""
        self.timeout_s = timeout_s

    # output ------------------------------------------------------------------------------
    def pump(self, seconds: float = 0.05) -> None:
        """Read what the program printed for up to ``seconds`` (keeps the pty from filling)."""
        try:
            self.raw += self.child.read_nonblocking(65536, timeout=seconds)
        except pexpect.TIMEOUT:
            pass
        except pexpect.EOF:
            time.sleep(seconds)

    @property
    def text(self) -> str:
        """Everything printed so far, escape sequences removed."""
        return _ANSI.sub("", self.raw)

    def wait(self, predicate: Callable[[], Any], what: str, timeout_s: float | None = None
             ) -> Any:
        """Pump output until ``predicate()`` is truthy; fail naming ``what`` otherwise."""
        deadline = time.monotonic() + (timeout_s or self.timeout_s)
        while time.monotonic() < deadline:
            value = predicate()
            if value:
                return value
            self.pump(0.03)
        tail = self.text[-1500:]
        raise AssertionError(f"timed out waiting for {what}; the terminal showed:\n{tail}")

    def wait_text(self, pattern: str, timeout_s: float | None = None, since: int = 0) -> str:
        """Wait until ``pattern`` (a regex) is on the screen after offset ``since``."""
        return self.wait(lambda: re.search(pattern, self.text[since:]), f"/{pattern}/",
                         timeout_s)

    # input -------------------------------------------------------------------------------
    def send(self, keys: str, gap_s: float = 0.15) -> None:
        """Type ``keys`` one at a time (a person does not type 10 keys in a millisecond)."""
        for ch in keys:
            self.child.send(ch)
            self.pump(gap_s)

    def press(self, key: bytes = b"x") -> int:
        """Write ``key`` to the pty master; the ``monotonic_ns`` just before the write."""
        t = time.monotonic_ns()
        os.write(self.child.child_fd, key)
        return t

    def program_pid(self) -> int:
        """The pid of the command bash runs (bash itself is the pty's session leader)."""
        pid = self.child.pid
        path = Path(f"/proc/{pid}/task/{pid}/children")
        kids = self.wait(lambda: path.read_text().split(), "the program's pid", 5.0)
        return int(kids[0])

    def signal_program(self, signum: int = signal.SIGTERM) -> int:
        """Send ``signum`` to the program; the ``monotonic_ns`` just before."""
        pid = self.program_pid()
        t = time.monotonic_ns()
        os.kill(pid, signum)
        return t

    # the end -----------------------------------------------------------------------------
    def exit_code(self) -> int:
        """Wait for the program to end; its exit code."""
        m = self.wait_text(r"EXIT=(\d+)")
        return int(m.group(1))

    def stty_after_exit(self) -> list[str]:
        """The settings of the same pty once the program is gone (``stty -a``'s words)."""
        self.wait_text(r"EXIT=\d+")
        self.wait(lambda: not self.child.isalive() and not self._more(), "bash to end", 5.0)
        after = self.text[self.text.rindex("EXIT="):]
        return after.replace(";", " ").split()

    def _more(self) -> bool:
        before = len(self.raw)
        self.pump(0.05)
        return len(self.raw) > before

    def close(self) -> None:
        """Make sure nothing is left running."""
        if self.child.isalive():
            self.child.terminate(force=True)


def latency_ms(tap: Path, press_ns: int) -> float:
    """Press -> first open command on the wire at or after the press, in milliseconds."""
    for ns, frame in read_tap(tap):
        if ns >= press_ns and frame == OPEN_FRAME:
            return (ns - press_ns) / 1e6
    raise AssertionError("no open command (SET_INPUTS 0) on the wire after the press")


def last_ref_before(tap: Path, t_ns: int) -> int | None:
    """The last reference the hand was sent before ``t_ns``."""
    before = [q for ns, q in refs(tap) if ns < t_ns]
    return before[-1] if before else None


def session_dir(sessions: Path) -> Path:
    """The one session folder a run wrote under ``sessions``."""
    found = [p.parent for p in sessions.glob("*/*/manifest.json")]
    assert len(found) == 1, found
    return found[0]


def check_session_files(folder: Path) -> dict[str, Any]:
    """Every file of a session parses; returns the manifest."""
    manifest = json.loads((folder / "manifest.json").read_text())
    journal = [json.loads(line) for line in
               (folder / "journal.jsonl").read_text().splitlines()]
    assert journal and all({"t", "utc", "source", "event"} <= set(e) for e in journal)
    for csv in folder.glob("*.csv"):
        frame = pd.read_csv(csv)
        if csv.name.startswith("responses"):
            assert list(frame.columns[:3]) == ["participant", "trial", "controller"]
            continue
        assert list(frame.columns[:5]) == THESIS_COLUMNS, csv
        assert not frame[THESIS_COLUMNS + ["t"]].isna().any().any(), f"torn row in {csv}"
    return manifest


def journal(folder: Path) -> list[dict[str, Any]]:
    """The session's journal lines (a torn last line is skipped)."""
    path = folder / "journal.jsonl"
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    return out


def echo_restored(words: list[str]) -> bool:
    """``stty -a`` says echo and canonical input are on."""
    return "echo" in words and "icanon" in words and "-echo" not in words


def confirm_checklist(term: Any, keys: str = "yyy") -> None:
    """Answer the three pre-run items (``[1/3]``..``[3/3]``) with ``keys``, one each."""
    for n, key in enumerate(keys, start=1):
        term.wait_text(rf"\[{n}/{len(keys)}\]")
        term.send(key)


def nudge_manual_q0(term: Any, tap: Path, nudges: str = "]]", to: int = 1000) -> None:
    """Start the manual q0 trial and close the hand by ``nudges`` until ``to`` is on the wire."""
    term.wait_text(r"calibrate_q0 › trial 1/1 › ready")
    term.send("\r")
    term.wait_text(r"manual q=0")
    term.send(nudges)
    term.wait(lambda: any(q == to for _, q in refs(tap)), f"q_ref {to} on the wire")


def press_x_and_expect_the_abort(term: Any) -> int:
    """Press ``x``: the program exits 3 and gives the terminal back; returns the press time."""
    press = term.press(b"x")
    assert term.exit_code() == 3
    assert echo_restored(term.stty_after_exit())
    return int(press)


def never_activated(tap: Path) -> None:
    """The devices answered (connect-time queries on the wire), and the hand was never
    switched on nor sent a reference."""
    frames = [frame for _, frame in read_tap(tap)]
    assert frames, "the run connected (the devices answer) before asking"
    commands = {frame[4] for frame in frames if len(frame) > 4}
    assert CMD_SET_INPUTS not in commands  # no reference was ever sent
    assert not any(f[4] == CMD_ACTIVATE and f[5] & 1 for f in frames if len(f) > 5)
