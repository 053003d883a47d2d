"""``handshake emulate`` as qbrobotics' own tools meet it: a ``--link`` name for their port
scan (made before the path is printed, gone at exit), ``--mode`` for a client on another
account, ``--acks qbapi``, one-line refusals of settings that cannot work, and a log that
names and counts what the emulated hand does not carry out."""

from __future__ import annotations

import os
import select
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import read_line_matching, stop_process

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO)}

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="ptys and symlinks: Linux")


def emulate(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "orchestrator", "emulate", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV)


def ask(path: str, request: bytes, want: int) -> bytes:
    """Open ``path`` as qbAPI does (non-blocking, exclusive, raw), send, read ``want`` bytes."""
    import fcntl
    import termios
    import tty

    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        fcntl.ioctl(fd, termios.TIOCEXCL)
        tty.setraw(fd)
        os.write(fd, request)
        got = b""
        while len(got) < want and select.select([fd], [], [], 2.0)[0]:
            chunk = os.read(fd, 256)
            if not chunk:  # hung up
                break
            got += chunk
        return got
    finally:
        os.close(fd)


def test_the_board_link_names_its_pty_with_the_mode_asked_and_goes_at_exit(tmp_path):
    link = tmp_path / "ttyUSB-fsr"
    proc = emulate("fsr-board", "--link", str(link), "--mode", "0666")
    try:
        port = read_line_matching(proc.stdout, r"/dev/pts/\d+", 10)
        assert os.readlink(link) == port  # there before the path is printed
        assert stat.S_IMODE(os.stat(port).st_mode) == 0o666
    finally:
        code = stop_process(proc)
    assert code == 0
    assert not link.is_symlink()
    assert f"{link} -> {port}" in proc.stderr.read().decode()


def test_the_hand_link_gives_each_client_a_fresh_pty_with_the_mode_asked(tmp_path):
    link = tmp_path / "ttyUSB-hand"
    proc = emulate("qb-hand", "--link", str(link), "--mode", "0666")
    ping = bytes.fromhex("3A3A01020000")
    try:
        printed = read_line_matching(proc.stdout, r"/dev/pts/\d+", 10)
        first = os.readlink(link)  # there before the path is printed
        assert first.startswith("/dev/pts/") and first != printed
        assert stat.S_IMODE(os.stat(first).st_mode) == 0o666
        assert stat.S_IMODE(os.stat(printed).st_mode) == 0o666
        assert ask(str(link), ping, 6) == ping
        second = os.readlink(link)
        assert second != first and stat.S_IMODE(os.stat(second).st_mode) == 0o666
        assert ask(str(link), ping, 6) == ping
        assert ask(printed, ping, 6) == ping  # the printed path serves as before
    finally:
        code = stop_process(proc)
    assert code == 0
    assert not link.is_symlink()
    assert f"{link} -> a fresh pty for each client" in proc.stderr.read().decode()


def test_a_stale_link_of_a_dead_emulator_is_replaced(tmp_path):
    link = tmp_path / "ttyUSB-hand"
    link.symlink_to("/dev/pts/987654")  # an emulator killed with SIGKILL left it
    proc = emulate("qb-hand", "--link", str(link))
    try:
        read_line_matching(proc.stdout, r"/dev/pts/\d+", 10)
        target = os.readlink(link)
        assert target != "/dev/pts/987654" and os.path.exists(target)
    finally:
        stop_process(proc)


@pytest.mark.parametrize("args,line", [
    (["qb-hand", "--firmware", "6", "--serial-number", "60010001"],
     "handshake emulate qb-hand: --serial-number needs --firmware 7 (the 6.x ping carries no "
     "serial number): add --firmware 7 or drop --serial-number"),
    (["qb-hand", "--serial-number", "60010001"],
     "handshake emulate qb-hand: --serial-number needs --firmware 7"),
    (["qb-hand", "--link", "{file}"],
     "handshake emulate qb-hand: --link {file}: exists and is not a symlink; choose another "
     "path"),
    (["fsr-board", "--link", "{missing}/ttyUSB-fsr"],
     "handshake emulate fsr-board: --link {missing}/ttyUSB-fsr: no directory {missing}"),
])  # fmt: skip
def test_settings_that_cannot_work_get_one_line_and_exit_2(tmp_path, args, line):
    file = tmp_path / "ttyUSB0"
    file.write_text("a real device node would be here")
    names = {"file": str(file), "missing": str(tmp_path / "missing")}
    args = [a.format(**names) for a in args]
    done = subprocess.run([sys.executable, "-m", "orchestrator", "emulate", *args],
                          capture_output=True, text=True, timeout=30, env=ENV)
    assert done.returncode == 2
    assert done.stdout == ""
    err = done.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(line.format(**names)), err
    assert file.read_text() == "a real device node would be here"


def test_a_mode_that_is_not_octal_is_refused_by_argparse():
    done = subprocess.run([sys.executable, "-m", "orchestrator", "emulate", "qb-hand",
                           "--mode", "rw-rw-rw-"], capture_output=True, text=True, timeout=30,
                          env=ENV)
    assert done.returncode == 2
    assert "'rw-rw-rw-' is not a file mode: give octal permission bits" in done.stderr


def test_acks_qbapi_answers_a_parameter_write_and_the_log_counts_what_was_not_done():
    proc = emulate("qb-hand", "--acks", "qbapi")
    try:
        port = read_line_matching(proc.stdout, r"/dev/pts/\d+", 10)
        set_limits = bytes.fromhex("3A3A010C0C000B0000000000004A3875")
        assert ask(port, set_limits, 6) == bytes.fromhex("3A3A01020101")
        calibrate, counters = bytes.fromhex("3A3A01020B0B"), bytes.fromhex("3A3A01028A8A")
        for request in (calibrate, calibrate, counters):
            assert ask(port, request + bytes.fromhex("3A3A01020000"), 6) == bytes.fromhex(
                "3A3A01020000")  # silence for the refused one, then the ping's reply
    finally:
        stop_process(proc)
    log = proc.stderr.read().decode().splitlines()
    assert "ACKs as qbAPI v6.1.0 expects them" in log[0]
    assert sum(line.startswith("qb SoftHand emulator: CALIBRATE (11): ") for line in log) == 1
    assert sum(line.startswith("qb SoftHand emulator: GET_COUNTERS (138): ") for line in log) == 1
    assert log[-1] == ("qb SoftHand emulator: not carried out: CALIBRATE (11) x2, "
                       "GET_COUNTERS (138) x1")


def _second_client(path: str) -> str:
    """What a second client gets: "answered", or how it was refused."""
    try:
        got = ask(path, bytes.fromhex("3A3A01020000"), 6)
    except OSError as exc:
        return f"refused: {exc.strerror}"
    return "answered" if got == bytes.fromhex("3A3A01020000") else f"refused: got {got!r}"


HOLD = r"""
import fcntl, os, sys, termios
fd = os.open(sys.argv[1], os.O_RDWR | os.O_NOCTTY)
if sys.argv[2] == "exclusive":
    fcntl.ioctl(fd, termios.TIOCEXCL)
print("held", flush=True)
sys.stdin.read()
"""


@pytest.mark.parametrize("held_through,how,second", [
    ("link", "exclusive", "refused"),
    ("printed", "exclusive", "refused"),
    ("link", "shared", "answered"),  # without TIOCEXCL a second client is let in
])  # fmt: skip
def test_while_the_hand_is_held_exclusively_a_second_client_of_the_link_is_hung_up(
    tmp_path, held_through, how, second
):
    link = tmp_path / "ttyUSB-hand"
    proc = emulate("qb-hand", "--link", str(link))
    holder = None
    try:
        printed = read_line_matching(proc.stdout, r"/dev/pts/\d+", 10)
        door = os.readlink(link)
        holder = subprocess.Popen([sys.executable, "-c", HOLD,
                                   str(link) if held_through == "link" else printed, how],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert holder.stdout.readline() == "held\n"
        end = time.monotonic() + 5
        while held_through == "link" and os.readlink(link) == door:
            assert time.monotonic() < end, "the link was not moved on to a fresh pty"
            time.sleep(0.001)  # else the second client opens the holder's own pty
        got = _second_client(str(link))
        holder.communicate(timeout=10)
        holder = None
        assert _second_client(str(link)) == "answered"  # once the holder has gone
    finally:
        if holder is not None:
            holder.kill()
        stop_process(proc)
    assert got.startswith(second), got
    hung_up = "while another client held the emulator exclusively: hung up"
    assert (hung_up in proc.stderr.read().decode()) == (second == "refused")
