"""``handshake emulate qb-hand|fsr-board`` takes any number of successive clients, also ones
that set ``TIOCEXCL`` as qbrobotics' qbAPI does, with emulator and client both running as an
unprivileged user (root may open an exclusive tty, which is why only this shows the bug)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import read_line_matching, stop_process

REPO = Path(__file__).resolve().parents[1]
PING = "3A3A01020000"

# One client: open, TIOCEXCL, check a second open is refused while it holds the port, talk,
# close, and open again at once; N times. The emulator clears the flag when inotify reports
# the close, so an open in the microseconds before that still finds it set (an unprivileged
# emulator cannot close that window: docs/hardware.md). Such an open is tried again at once,
# for at most 1 s, and the time it took is printed: "i held answer waited_us". A "probe"
# says nothing and closes at once, as a port scan does.
CLIENT = r"""
import errno, fcntl, os, select, sys, termios, time, tty
path, kind, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
for i in range(n):
    t0 = time.perf_counter()
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
            break
        except OSError as exc:
            if exc.errno != errno.EBUSY or time.perf_counter() - t0 > 1.0:
                print(f"ERROR {i} {exc}", flush=True)
                sys.exit(1)
    waited_us = round((time.perf_counter() - t0) * 1e6)
    fcntl.ioctl(fd, termios.TIOCEXCL)
    tty.setraw(fd)
    try:
        os.close(os.open(path, os.O_RDWR | os.O_NOCTTY))
        held = "shared"
    except OSError as exc:
        held = "exclusive" if exc.errno == errno.EBUSY else str(exc)
    if kind == "qb":
        os.write(fd, bytes.fromhex("3A3A01020000"))
    got, end = b"", time.monotonic() + 3.0
    want = {"qb": 6, "fsr": 40, "probe": 0}[kind]  # a probe closes at once (the board boots)
    while len(got) < want and time.monotonic() < end:
        if select.select([fd], [], [], 0.1)[0]:
            got += os.read(fd, 256)
    os.close(fd)  # and straight back to the top: no pause before the next open
    print(i, held, got[:6].hex().upper() if kind == "qb" else len(got), waited_us, flush=True)
"""
# the emulator wakes on the close: median 0.06-3.6 ms on this VM (the board, streaming, is the
# slower); before, it slept on a 10 ms timer and the median was 8 ms
WINDOW_MEDIAN_US = 5000


def _unprivileged() -> list[str]:
    """The command prefix that runs as ``nobody`` (skip the test where that is impossible;
    see ``bench/_pty.py: unprivileged_prefix``)."""
    from bench._pty import unprivileged_prefix

    prefix, why = unprivileged_prefix()
    if prefix is None:
        pytest.skip(why)
    return prefix


@pytest.mark.stall_guard  # the window is a wall-clock wake-up
@pytest.mark.parametrize("device,kind", [("qb-hand", "qb"), ("fsr-board", "fsr"),
                                         ("fsr-board", "probe")])
def test_twenty_exclusive_clients_reconnecting_at_once_each_connect_as_an_unprivileged_user(
    tmp_path, device, kind
):
    prefix = _unprivileged()
    env = {**os.environ, "PYTHONPATH": str(REPO), "HOME": "/tmp"}
    client = tmp_path / "client.py"
    client.write_text(CLIENT)
    client.chmod(0o644)
    tmp_path.chmod(0o755)
    emulator = subprocess.Popen([*prefix, sys.executable, "-m", "orchestrator", "emulate",
                                 device], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                cwd="/", env=env)
    try:
        port = read_line_matching(emulator.stdout, r"/dev/pts/\d+", 10)
        done = subprocess.run([*prefix, sys.executable, str(client), port, kind, "20"],
                              capture_output=True, text=True, timeout=120, cwd="/", env=env)
    finally:
        stop_process(emulator)
    lines = done.stdout.splitlines()
    assert done.returncode == 0, (lines[-3:], done.stderr)
    assert len(lines) == 20
    waits = sorted(int(line.split()[3]) for line in lines[1:])  # the first open had no close
    assert waits[len(waits) // 2] <= WINDOW_MEDIAN_US, f"reopen waits (us): {waits}"
    for n, line in enumerate(lines):
        index, held, answer, _waited = line.split()
        assert int(index) == n
        assert held == "exclusive"  # the client's TIOCEXCL holds while it has the port
        if kind == "qb":
            assert answer == PING  # the hand answered the ping on every connection
        elif kind == "fsr":
            assert int(answer) >= 40  # the board streamed to every connection


def test_after_twenty_exclusive_clients_handshake_run_connects_and_x_opens_the_hand(tmp_path):
    """The fault's five checks, all as ``nobody``: the run connects after the reconnects,
    ``x`` exits 3 with its line, the open is on the wire in time, the manifest says why, and
    every file parses."""
    from tests.terminal_drive import (
        Term,
        check_session_files,
        confirm_checklist,
        latency_ms,
        nudge_manual_q0,
        press_x_and_expect_the_abort,
        session_dir,
    )

    prefix = _unprivileged()
    env = {**os.environ, "PYTHONPATH": str(REPO), "HOME": "/tmp"}
    shared = tmp_path / "shared"
    shared.mkdir()
    for path in (tmp_path, shared):
        path.chmod(0o777)
    tap, client = shared / "hand.tap", shared / "client.py"
    client.write_text(CLIENT)
    protocol = shared / "protocol.yaml"
    protocol.write_text("name: reconnect_run\nphases:\n  - {kind: calibrate_q0, mode: manual, "
                        "coarse_step: 500, fine_step: 100, q_limit: 15000}\n")
    hand = subprocess.Popen([*prefix, sys.executable, "-m", "orchestrator", "emulate", "qb-hand",
                             "--wiretap", str(tap)], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, cwd="/", env=env)
    board = subprocess.Popen([*prefix, sys.executable, "-m", "orchestrator", "emulate",
                              "fsr-board"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                             cwd="/", env=env)
    term = None
    try:
        hand_port = read_line_matching(hand.stdout, r"/dev/pts/\d+", 10)
        board_port = read_line_matching(board.stdout, r"/dev/pts/\d+", 10)
        for port, kind in ((hand_port, "qb"), (board_port, "fsr")):
            done = subprocess.run([*prefix, sys.executable, str(client), port, kind, "20"],
                                  capture_output=True, text=True, timeout=120, cwd="/", env=env)
            assert done.returncode == 0, done.stdout[-200:]
        sessions = shared / "sessions"
        term = Term([*prefix, sys.executable, "-m", "orchestrator", "run", str(protocol),
                     "--participant", "P01", "--hand", hand_port, "--sensors", board_port,
                     "--sessions", str(sessions), "--force"], cwd=shared)
        confirm_checklist(term)  # the calibration item follows the q0 phase
        nudge_manual_q0(term, tap)
        press = press_x_and_expect_the_abort(term)
    finally:
        if term is not None:
            term.close()
        stop_process(hand)
        stop_process(board)
    assert "run aborted: operator pressed x" in term.text
    assert latency_ms(tap, press) <= 20.0
    manifest = check_session_files(session_dir(sessions))
    assert manifest["status"] == "aborted" and manifest["reason"] == "operator pressed x"
    assert manifest["hand_opened"] is True


# Holds the port exclusively until its stdin closes.
HOLDER = r"""
import fcntl, os, sys, termios
fd = os.open(sys.argv[1], os.O_RDWR | os.O_NOCTTY)
fcntl.ioctl(fd, termios.TIOCEXCL)
print("held", flush=True)
sys.stdin.read()
"""
DRIVER = r"""
import sys
from hardware.base import DeviceError
from hardware.fsr.driver import FsrBoard
from hardware.qb.driver import SoftHand
from orchestrator.control.clock import MonotonicClock
device = (SoftHand if sys.argv[2] == "qb-hand" else FsrBoard)(sys.argv[1], clock=MonotonicClock())
try:
    device.connect()
except DeviceError as exc:
    print(exc)
"""


@pytest.mark.parametrize("device", ["qb-hand", "fsr-board"])
def test_a_port_held_exclusively_makes_the_driver_say_to_retry(tmp_path, device):
    from hardware.base import BUSY

    prefix = _unprivileged()
    env = {**os.environ, "PYTHONPATH": str(REPO), "HOME": "/tmp"}
    emulator = subprocess.Popen([*prefix, sys.executable, "-m", "orchestrator", "emulate",
                                 device], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                cwd="/", env=env)
    holder = None
    try:
        port = read_line_matching(emulator.stdout, r"/dev/pts/\d+", 10)
        holder = subprocess.Popen([*prefix, sys.executable, "-c", HOLDER, port], cwd="/",
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                  env=env)
        assert holder.stdout.readline() == "held\n"
        done = subprocess.run([*prefix, sys.executable, "-c", DRIVER, port, device],
                              capture_output=True, text=True, timeout=60, cwd="/", env=env)
    finally:
        if holder is not None:
            holder.communicate(timeout=10)
        stop_process(emulator)
    assert done.returncode == 0, done.stderr
    line = done.stdout.strip()
    assert "[Errno 16] Device or resource busy" in line, line
    assert line.endswith(f"); {BUSY}")


def _reopen_at_once(prefix: list[str], n: int = 200, link: Path | None = None) -> dict:
    """bench/reopen_client.py (qbAPI's open, a ping, close, reopen at once; no retry) against
    a qb-hand emulator, both run with ``prefix``, on the printed pty or on ``--link``: the
    client's JSON line."""
    env = {**os.environ, "PYTHONPATH": str(REPO), "HOME": "/tmp"}
    extra = ["--link", str(link)] if link is not None else []
    emulator = subprocess.Popen([*prefix, sys.executable, "-m", "orchestrator", "emulate",
                                 "qb-hand", *extra], stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, cwd="/", env=env)
    try:
        port = read_line_matching(emulator.stdout, r"/dev/pts/\d+", 10)
        done = subprocess.run([*prefix, sys.executable, str(REPO / "bench" / "reopen_client.py"),
                               str(link or port), str(n)], capture_output=True, text=True,
                              timeout=120, cwd="/", env=env)
    finally:
        stop_process(emulator)
    assert done.returncode == 0, done.stderr[-500:]
    return json.loads(done.stdout)


def test_a_root_client_reopening_at_once_gets_in_200_times_with_its_settings_untouched():
    """Root ignores TIOCEXCL, so it got in before the emulator had seen its close, and the
    emulator's after-close reset then put the port back to blocking reads at 38400 baud."""
    if sys.platform != "linux" or os.geteuid() != 0:
        pytest.skip("needs root: only a root client reopens through the exclusive flag")
    got = _reopen_at_once([])
    assert got["errors"] == []
    assert (got["opened"], got["answered"], got["settings_untouched"]) == (200, 200, 200), got
    assert got["found_as_left"] == 199  # each reopen found what the last close left
    assert got["final_settings_untouched"] is True


def test_an_unprivileged_client_reopening_at_once_finds_its_settings_as_it_left_them():
    """As ``nobody`` an open in the microseconds before the emulator has seen the close still
    gets EBUSY (the kernel keeps a pty's exclusive flag; see the next test); every open that
    gets in is answered and finds the settings the last client left, never a reset."""
    got = _reopen_at_once(_unprivileged())
    assert got["uid"] != 0 and got["errors"] == []
    print(f"unprivileged immediate reopens: {got['opened']}/{got['tries']} in")
    assert got["opened"] > 0
    assert got["answered"] == got["settings_untouched"] == got["opened"], got
    assert got["found_as_left"] == got["opened"] - 1
    assert got["final_settings_untouched"] is True


def test_an_unprivileged_client_reopening_the_link_at_once_gets_in_200_of_200(tmp_path):
    """Through ``--link`` each open reaches a pty nobody has opened yet, so the flag the last
    connection left cannot refuse it: every immediate reopen gets in and is answered. Each
    connection starts from a fresh port's settings, as after replugging an adapter."""
    tmp_path.chmod(0o777)
    got = _reopen_at_once(_unprivileged(), link=tmp_path / "ttyUSB-hand")
    assert got["uid"] != 0 and got["errors"] == []
    assert (got["opened"], got["answered"], got["settings_untouched"]) == (200, 200, 200), got


EXCLUSIVE_AFTER_CLOSE = r"""
import errno, fcntl, os, sys, termios, time
path = sys.argv[1]
fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
fcntl.ioctl(fd, termios.TIOCEXCL)
os.close(fd)  # the last descriptor on the slave: nobody else has it open
time.sleep(0.2)
try:
    os.close(os.open(path, os.O_RDWR | os.O_NOCTTY))
    print("in")
except OSError as exc:
    print(errno.errorcode[exc.errno])
"""


def test_a_ptys_exclusive_flag_outlives_its_last_client_so_the_emulator_must_clear_it():
    """Why ``hardware.pty_link`` keeps a slave descriptor: on a USB adapter the flag goes with
    the tty at the last close, but a pty's slave lives as long as its master. With no other
    slave descriptor anywhere, the flag still refuses an unprivileged open 200 ms after the
    last close, and only a descriptor already open can clear it. If a kernel ever drops the
    flag at the slave's last close, this fails, and the link can stop holding one."""
    import tty

    prefix = _unprivileged()
    master, slave = os.openpty()
    try:
        tty.setraw(slave)
        path = os.ttyname(slave)
        os.chmod(path, 0o666)
        os.close(slave)  # no slave descriptor left anywhere
        slave = -1
        done = subprocess.run([*prefix, sys.executable, "-c", EXCLUSIVE_AFTER_CLOSE, path],
                              capture_output=True, text=True, timeout=30, cwd="/")
    finally:
        os.close(master)
        if slave >= 0:
            os.close(slave)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "EBUSY"
