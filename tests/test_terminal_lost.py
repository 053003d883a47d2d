"""The three ways a run notices that its terminal went away, on real pipes and ptys: the
output's reader gone (POLLERR), the keys' terminal closed (EOF/EIO), and single-key mode put
back after a continue. End to end: tests/test_terminal_ways_out.py."""

from __future__ import annotations

import os
import sys
import termios
import threading

import pytest

from orchestrator.operator import signals
from orchestrator.operator.inputs import OperatorInput
from orchestrator.operator.keys import KeyReader
from orchestrator.operator.terminal_watch import OutputWatch, gone

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="ptys and poll semantics")


def test_the_output_watch_sees_a_pipe_whose_reader_went_away_at_once():
    read_end, write_end = os.pipe()
    lost: list[str] = []
    got = threading.Event()
    with os.fdopen(write_end, "w") as out:
        with OutputWatch(lambda why: (lost.append(why), got.set()), stream=out):
            assert not gone(write_end)
            os.close(read_end)
            assert got.wait(1.0)
        assert gone(write_end)
    assert lost == ["display: stdout closed"]


def test_the_output_watch_stays_quiet_on_a_file_and_stops_when_asked(tmp_path):
    with (tmp_path / "log").open("w") as out:
        with OutputWatch(lambda why: pytest.fail(why), stream=out) as watch:
            pass
    assert watch._thread is not None and not watch._thread.is_alive()


@pytest.mark.parametrize("with_on_lost", [True, False], ids=["run", "checklist"])
def test_the_keys_terminal_closing_calls_on_lost_and_without_it_the_reader_just_ends(
        with_on_lost):
    master, slave = os.openpty()
    lost: list[str] = []
    got = threading.Event()
    reader = KeyReader(OperatorInput(), stream=slave,
                       on_lost=(lambda why: (lost.append(why), got.set()))
                       if with_on_lost else None)
    reader.start()
    os.close(master)
    if with_on_lost:
        assert got.wait(2.0)
        assert lost[0] in ("keys: end of input", "keys: Input/output error"), lost
    reader._thread.join(2.0)
    assert not reader.running
    reader.stop()
    os.close(slave)
    if not with_on_lost:
        assert lost == []  # the checklist's reader: its owner sees it end ("eof")


def test_a_continue_puts_single_key_mode_back():
    master, slave = os.openpty()
    reader = KeyReader(OperatorInput(), stream=slave)
    reader.start()
    try:
        attrs = termios.tcgetattr(slave)
        assert not attrs[3] & termios.ICANON  # cbreak
        attrs[3] |= termios.ICANON | termios.ECHO  # what a shell's fg leaves
        termios.tcsetattr(slave, termios.TCSANOW, attrs)
        signals._continued()  # what the signal thread calls on SIGCONT
        assert not termios.tcgetattr(slave)[3] & termios.ICANON
    finally:
        reader.stop()
        os.close(master)
        os.close(slave)
    signals._continued()  # after stop(): the reader is no longer listening


# A session leader with the pty as its controlling terminal, in the foreground; its child
# moves to a process group of its own (the background, as after `bg`) and reads keys there
# the way a run does: SIGTTIN ignored, the reader with on_lost.
BACKGROUND = r"""
import os, signal, sys, time
os.setsid()
fd = os.open(sys.argv[1], os.O_RDWR)  # a session leader's first tty: its controlling one
os.tcsetpgrp(fd, os.getpgrp())
pid = os.fork()
if pid == 0:
    os.setpgid(0, 0)  # a group of its own: not the terminal's foreground group
    from orchestrator.operator import signals
    from orchestrator.operator.inputs import OperatorInput
    from orchestrator.operator.keys import KeyReader
    lost = []
    with signals.signals_to_emergency(lambda reason, source: None):
        reader = KeyReader(OperatorInput(), stream=fd, on_lost=lost.append).start()
        deadline = time.monotonic() + 5
        while not lost and time.monotonic() < deadline:
            time.sleep(0.01)
        reader.stop()
    print(lost[0] if lost else "not noticed", flush=True)
    os._exit(0)
os.waitpid(pid, 0)
"""


def test_a_run_in_the_background_is_a_lost_terminal_not_a_stopped_process():
    import subprocess

    master, slave = os.openpty()
    try:
        done = subprocess.run([sys.executable, "-c", BACKGROUND, os.ttyname(slave)],
                              capture_output=True, text=True, timeout=30,
                              env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    finally:
        os.close(master)
        os.close(slave)
    assert done.stdout.strip() == "the run is in the background, where no key reaches it", (
        done.stdout, done.stderr[-800:])
