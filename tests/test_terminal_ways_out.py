"""Every way out of a real run at the terminal opens the hand and records why.

``handshake run`` of the user study (its hardware, calibration and safety blocks as shipped,
one C3 trial) against ``handshake emulate qb-hand --wiretap`` and ``handshake emulate
fsr-board`` in their own processes (one pair for the whole module), in a pseudo-terminal (and
once in tmux). Each event comes mid-handshake with q_ref above 5000 on the wire. For each:
the open command (SET_INPUTS 0) on the wire within 20 ms of the event, the manifest's status
and reason, the journal's last event, and ``handshake resume`` at the terminal completing
the session.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from tests.conftest import one_line
from tests.terminal_drive import (
    LATENCIES_MS,
    PTY_REALTIME,
    Term,
    check_session_files,
    confirm_checklist,
    echo_restored,
    journal,
    latency_ms,
    pty_emulators,
    refs,
    session_dir,
)

pytestmark = PTY_REALTIME

ROOT = Path(__file__).resolve().parent.parent
BUDGET_MS = 20.0
HIGH_Q = 5000
# every FSR pressed a little: contact from the start, F_h well under the trip
BOARD_COUNTS = ("--counts", "250,250,0")


def study_protocol(folder: Path) -> Path:
    """protocols/user_study.yaml with one C3 trial after a q0 found in two coarse steps."""
    data = yaml.safe_load((ROOT / "protocols" / "user_study.yaml").read_text())
    cal, study = data["phases"]
    cal.update(coarse_step=2500)
    study.update(controllers=["C3"], repetitions=1, order="fixed", max_trial_s=60)
    path = folder / "user_study_c3.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    """(hand port, board port, wire tap, protocol): one emulator pair for every case."""
    folder = tmp_path_factory.mktemp("ways_out")
    with pty_emulators(folder, BOARD_COUNTS) as (hand, board, tap):
        yield hand, board, tap, study_protocol(folder)


@pytest.fixture(scope="module", autouse=True)
def latency_summary():
    """Print every event-to-wire figure of this file (run with -s)."""
    yield
    mine = {k: v for k, v in LATENCIES_MS.items() if k.startswith("ways out:")}
    if mine:
        print("\nevent -> open command on the wire:")
        for name, ms in mine.items():
            print(f"  {name:40s} {ms:6.2f} ms")


def run_args(rig, sessions: Path, participant: str) -> list[str]:
    hand, board, _tap, protocol = rig
    return ["handshake", "run", str(protocol), "--participant", participant, "--hand", hand,
            "--sensors", board, "--sessions", str(sessions), "--force"]


def to_mid_handshake(term, tap: Path, sessions: Path, keys=None) -> Path:
    """Checklist, q0 in two steps, the trial started: returns the session folder once
    q_ref > HIGH_Q is on the wire during a handshake. ``keys(text)`` types (default: the
    terminal)."""
    send = keys or term.send
    for n in range(1, 4):
        term.wait_text(rf"\[{n}/3\]")
        send("y")
    mark = len(refs(tap))
    term.wait_text(r"calibrate_q0 . trial 1/1 . ready")
    send("\r")
    term.wait_text(r"manual q=0")
    send("]]")
    term.wait(lambda: any(q == 5000 for _, q in refs(tap)[mark:]), "q0 5000 on the wire")
    send("c")
    term.wait_text(r"Checklist: Calibration is loaded")
    folder = session_dir(sessions)
    send("\r")
    term.wait(lambda: any(e["event"] == "checklist_confirmed" and e["item"] == "calibration"
                          for e in journal(folder)), "the calibration item confirmed")
    send("\r")
    term.wait(lambda: any(e["event"] == "handshake_started" for e in journal(folder)),
              "a handshake", timeout_s=30)
    term.wait(lambda: refs(tap)[-1][1] > HIGH_Q, f"q_ref > {HIGH_Q} on the wire")
    term.pump(0.2)
    return folder


def check_the_way_out(folder: Path, tap: Path, event_ns: int, name: str, reason: str
                      ) -> None:
    """The open in time, after a closure above HIGH_Q; the manifest; the journal's end."""
    before = [q for ns, q in refs(tap) if ns < event_ns]
    assert before and before[-1] > HIGH_Q, before[-5:]
    lat = latency_ms(tap, event_ns)
    LATENCIES_MS[f"ways out: {name}"] = lat
    print(f"\n{name}: event -> open command on the wire {lat:.2f} ms")
    assert lat <= BUDGET_MS
    manifest = check_session_files(folder)
    assert manifest["status"] == "aborted", manifest["status"]
    assert manifest["reason"] == reason
    assert manifest["hand_opened"] is True
    last = journal(folder)[-1]
    assert last["event"] == "run_ended" and last["reason"] == reason, last


def resume_completes(rig, folder: Path, cwd: Path, previous_reason: str) -> None:
    """``handshake resume`` at the terminal: the hand is opened before the checklist, the
    journal says how the last run ended, and the session completes."""
    hand, board, tap, _protocol = rig
    mark = len(refs(tap))
    term = Term(["handshake", "resume", str(folder), "--hand", hand, "--sensors", board,
                 "--force"], cwd=cwd)
    try:
        term.wait_text(r"\[1/3\]")
        assert refs(tap)[mark:][0][1] == 0  # the open, before the checklist asks
        assert "its motor is off" in term.text
        confirm_checklist(term, "yyy")
        term.wait_text(r"\[3/3\] The robot hand is open \(sent open, motor off\), the "
                       r"participant's hand is free and unhurt")
        term.wait_text(r"Checklist: Calibration is loaded")
        mark = len(journal(folder))
        term.send("\r")
        term.wait(lambda: any(e["event"] == "checklist_confirmed" for e in
                              journal(folder)[mark:]), "the calibration item confirmed")
        term.send("\r")
        term.wait_text(r"C3 . (waiting|handshaking)")
        term.send("e")
        term.wait_text(r"Q1 \(1/5\)")
        term.send("44444")
        term.wait_text(r"Q1=4\s+Q2=4\s+Q3=4\s+Q4=4\s+Q5=4")
        term.send("\r")
        assert term.exit_code() == 0
        assert echo_restored(term.stty_after_exit())
    finally:
        term.close()
    manifest = check_session_files(folder)
    assert manifest["status"] == "completed"
    resumed = [e for e in journal(folder) if e["event"] == "resumed"][-1]
    assert resumed["previous_status"] == "aborted"
    assert resumed["previous_reason"] == previous_reason
    assert manifest["resumes"][-1]["previous_reason"] == previous_reason


@pytest.mark.parametrize(("how", "reason", "code"), [
    ("SIGHUP", "terminal lost (SIGHUP)", 129),
    ("Ctrl-\\", "interrupted (Ctrl-\\, SIGQUIT)", 131),
    ("SIGUSR1", "signal SIGUSR1", 138),
    ("Ctrl-Z", "stopped by Ctrl-Z (SIGTSTP): a run is never suspended with the hand closed",
     148),
])
def test_a_signal_mid_handshake_opens_the_hand_within_20_ms_and_resume_completes(
        rig, tmp_path, how, reason, code):
    sessions, tap = tmp_path / "sessions", rig[2]
    term = Term(run_args(rig, sessions, "W01"), cwd=tmp_path)
    try:
        folder = to_mid_handshake(term, tap, sessions)
        if how.startswith("SIG"):
            event = term.signal_program(getattr(signal, how))
        else:  # the terminal turns the key into the signal (ISIG stays on)
            event = term.press(b"\x1c" if how == "Ctrl-\\" else b"\x1a")
        assert term.exit_code() == code
        assert echo_restored(term.stty_after_exit())
    finally:
        term.close()
    check_the_way_out(folder, tap, event, how, reason)
    assert f"run aborted: {reason}" in term.text
    resume_completes(rig, folder, tmp_path, reason)


def test_tmux_killed_under_a_run_is_a_lost_terminal(rig, tmp_path):
    """The window goes (``tmux kill-session``): SIGHUP, even with the shell ignoring it."""
    if shutil.which("tmux") is None:
        pytest.skip("tmux is not installed")
    sessions, tap = tmp_path / "sessions", rig[2]
    socket, rc = f"ways-out-{os.getpid()}", tmp_path / "rc"
    line = " ".join(f"'{a}'" for a in run_args(rig, sessions, "W02"))
    tmux = ["tmux", "-L", socket]
    env = {**os.environ, "TERM": "xterm-256color"}
    subprocess.run([*tmux, "new-session", "-d", "-x", "80", "-y", "24", "-s", "run",
                    f"trap '' HUP; {line}; echo $? > {rc}"], check=True, env=env,
                   cwd=tmp_path)
    screen = TmuxScreen(tmux)
    # a control-mode client, attached before: the kill is one line to the server, so the
    # time stamp does not include starting a tmux client
    control = subprocess.Popen([*tmux, "-C", "attach-session", "-t", "run"],
                               stdin=subprocess.PIPE, stdout=subprocess.DEVNULL)
    try:
        folder = to_mid_handshake(screen, tap, sessions, keys=screen.send)
        assert control.stdin is not None
        event = time.monotonic_ns()
        control.stdin.write(b"kill-session -t run\n")
        control.stdin.flush()
        screen.wait(rc.exists, "the run's exit code", 20)
    finally:
        subprocess.run([*tmux, "kill-server"], capture_output=True)
        control.kill()
        control.wait()
    assert rc.read_text().strip() == "129"
    # the hang-up, the keys' end and the display's output seeing it are one event: whichever
    # is first names it
    reason = json.loads((folder / "manifest.json").read_text())["reason"]
    assert reason in ("terminal lost (SIGHUP)", "terminal lost (display: stdout hung up)",
                      "terminal lost (keys: end of input)"), reason
    check_the_way_out(folder, tap, event, "tmux kill-session", reason)
    resume_completes(rig, folder, tmp_path, reason)


class TmuxScreen(Term):
    """A tmux pane read as ``Term`` reads a pty (``wait``, ``wait_text`` are Term's)."""

    def __init__(self, tmux: list[str]) -> None:  # no pty of its own: Term.__init__ not called
        self.tmux = tmux
        self.raw = ""
        self.timeout_s = 30.0

    def pump(self, seconds: float = 0.05) -> None:
        time.sleep(seconds)
        done = subprocess.run([*self.tmux, "capture-pane", "-p", "-S", "-200", "-t", "run"],
                              capture_output=True, text=True)
        self.raw += done.stdout

    def send(self, keys: str, gap_s: float = 0.15) -> None:
        for ch in keys:
            key = ["Enter"] if ch == "\r" else ["-l", ch]
            subprocess.run([*self.tmux, "send-keys", "-t", "run", *key], check=True)
            time.sleep(gap_s)


def test_a_closed_stdout_is_a_lost_terminal(rig, tmp_path):
    """``handshake run ... | reader``: the reader goes; the run stops at once."""
    sessions, tap = tmp_path / "sessions", rig[2]
    flag, stamp = tmp_path / "close-now", tmp_path / "closed-at"
    reader = tmp_path / "reader.py"
    reader.write_text(READER)
    line = " ".join(f"'{a}'" for a in run_args(rig, sessions, "W03"))
    term = Term(["bash", "-c", f"{line} | {sys.executable} {reader} {flag} {stamp}; "
                 "exit ${PIPESTATUS[0]}"], cwd=tmp_path)
    try:
        folder = to_mid_handshake(term, tap, sessions)
        flag.touch()
        term.wait(stamp.exists, "the reader to close the pipe", 5)
        assert term.exit_code() == 129
    finally:
        term.close()
    reason = "terminal lost (display: stdout closed)"
    check_the_way_out(folder, tap, int(stamp.read_text()), "stdout closed", reason)
    resume_completes(rig, folder, tmp_path, reason)


# Copies the run's output to the terminal until the flag file appears, then closes the pipe
# and writes when it did (time.monotonic_ns, the wire tap's clock).
READER = r"""
import os, select, sys, time
flag, stamp = sys.argv[1], sys.argv[2]
while not os.path.exists(flag):
    if select.select([0], [], [], 0.02)[0]:
        data = os.read(0, 65536)
        if not data:
            break
        os.write(1, data)
t = time.monotonic_ns()
os.close(0)
open(stamp, "w").write(str(t))
"""


def test_eof_on_the_keys_is_a_lost_terminal(rig, tmp_path):
    """The keys come from a terminal that is not the run's controlling one, so its end
    sends no SIGHUP: only the key reader can notice it."""
    sessions, tap = tmp_path / "sessions", rig[2]
    master, slave = os.openpty()
    keys_tty = os.ttyname(slave)
    term = Term(["bash", "-c", " ".join(f"'{a}'" for a in run_args(rig, sessions, "W04"))
                 + f" < {keys_tty}"], cwd=tmp_path)

    def keys(text: str) -> None:
        for ch in text:
            os.write(master, ch.encode())
            term.pump(0.15)

    try:
        folder = to_mid_handshake(term, tap, sessions, keys=keys)
        event = time.monotonic_ns()
        os.close(master)
        os.close(slave)
        assert term.exit_code() == 129
    finally:
        term.close()
    manifest = json.loads((folder / "manifest.json").read_text())
    reason = manifest["reason"]
    assert reason in ("terminal lost (keys: end of input)",
                      "terminal lost (keys: Input/output error)"), reason
    check_the_way_out(folder, tap, event, "EOF on the keys", reason)
    resume_completes(rig, folder, tmp_path, reason)


def test_a_second_resume_or_run_is_refused_and_x_is_one_key_after_stop_and_continue(
        rig, tmp_path):
    """While a run holds the session and the ports: ``resume`` of it exits 2 naming the
    owner, a second ``run`` on the same ports exits 2 naming it, and neither touches the
    hand. Then SIGSTOP, the terminal put in line mode (as a shell's ``fg`` leaves it),
    SIGCONT: ``x`` alone still stops the run."""
    hand, board, tap, protocol = rig
    sessions = tmp_path / "sessions"
    term = Term(run_args(rig, sessions, "W05"), cwd=tmp_path)
    try:
        folder = to_mid_handshake(term, tap, sessions)
        pid = term.program_pid()
        again = subprocess.run(["handshake", "resume", str(folder), "--hand", hand,
                                "--sensors", board, "--force"], capture_output=True,
                               text=True, stdin=subprocess.DEVNULL, cwd=tmp_path, timeout=60)
        assert again.returncode == 2, again.stderr
        assert f"in use by handshake pid {pid}" in again.stderr
        other = subprocess.run(run_args(rig, tmp_path / "other", "W06"), capture_output=True,
                               text=True, stdin=subprocess.DEVNULL, cwd=tmp_path, timeout=60)
        assert other.returncode == 2, other.stderr
        assert f"in use by pid {pid}" in one_line(other)
        assert not list((tmp_path / "other").glob("*/*/manifest.json"))
        assert json.loads((folder / "manifest.json").read_text())["status"] == "running"
        assert refs(tap)[-1][1] > HIGH_Q  # the live run still drives the hand

        os.kill(pid, signal.SIGSTOP)
        import termios

        attrs = termios.tcgetattr(term.child.child_fd)
        attrs[3] |= termios.ICANON | termios.ECHO
        termios.tcsetattr(term.child.child_fd, termios.TCSANOW, attrs)
        os.kill(pid, signal.SIGCONT)
        term.pump(0.1)
        event = term.press(b"x")  # no Enter
        assert term.exit_code() == 3
    finally:
        term.close()
    check_the_way_out(folder, tap, event, "x after SIGSTOP/SIGCONT", "operator pressed x")
    resume_completes(rig, folder, tmp_path, "operator pressed x")
