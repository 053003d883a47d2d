"""The key reader in a real pseudo-terminal: keys become events, x stops at once, the terminal
comes back as it was."""

from __future__ import annotations

import os
import statistics
import termios
import threading
import time

import pytest
from hypothesis import given
from hypothesis import strategies as st

from orchestrator.operator.inputs import OperatorInput
from orchestrator.operator.keys import (
    DEFAULT_KEYMAP,
    KeyDecoder,
    KeyReader,
    key_help,
    make_keymap,
    phase_keymaps,
)
from orchestrator.operator.snapshot import Snapshot, SnapshotBox
from orchestrator.protocol import parse_text


@pytest.fixture
def pty():
    master, slave = os.openpty()
    yield master, slave
    for fd in (master, slave):
        try:
            os.close(fd)
        except OSError:
            pass


def _events(inputs: OperatorInput, n: int, timeout_s: float = 2.0):
    """Wait until ``n`` events are queued (the reader thread is asynchronous)."""
    got = []
    deadline = time.monotonic() + timeout_s
    while len(got) < n and time.monotonic() < deadline:
        got += inputs.drain()
        time.sleep(0.002)
    return [(e.kind, e.value) for e in got]


class _Recorder:
    """An emergency handler that notes when it was called."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, str, float, str]] = []
        self.called = threading.Event()

    def __call__(self, reason: str, source: str) -> None:
        self.calls.append((reason, source, time.perf_counter(), threading.current_thread().name))
        self.called.set()


def test_keys_map_to_operator_events(pty):
    master, slave = pty
    inputs = OperatorInput()
    with KeyReader(inputs, stream=slave):
        os.write(master, b"n\re][{}c+-=pr1734q\x7fE")
        got = _events(inputs, 20)
    assert got == [
        ("start", None),
        ("start", None),
        ("end_trial", None),
        ("jog", 500),
        ("jog", -500),
        ("jog", -100),
        ("jog", 100),
        ("confirm", None),
        ("delay", 0.01),
        ("delay", -0.01),
        ("delay", 0.01),
        ("pause", None),
        ("resume", None),
        ("answer", 1),
        ("answer", 7),
        ("answer", 3),
        ("answer", 4),
        ("quit", None),
        ("correct", None),
        ("end_trial", None),
    ]


def test_arrow_keys_jog_even_when_split_across_reads(pty):
    master, slave = pty
    inputs = OperatorInput()
    with KeyReader(inputs, stream=slave, keymap=make_keymap(coarse_step=250, fine_step=50)):
        os.write(master, b"\x1b[A\x1b[B\x1b[C")
        os.write(master, b"\x1b")
        time.sleep(0.01)  # shorter than the reader's escape timeout
        os.write(master, b"[D")
        got = _events(inputs, 4)
    assert got == [("jog", 250), ("jog", -250), ("jog", 50), ("jog", -50)]


def test_enter_confirms_while_a_prompt_is_shown(pty):
    master, slave = pty
    inputs = OperatorInput()
    box = SnapshotBox()
    with KeyReader(inputs, stream=slave, box=box):
        os.write(master, b"\r")
        assert _events(inputs, 1) == [("start", None)]
        box.value = Snapshot(prompt="Q1 (1/5): Quality of the handshake")
        os.write(master, b"\r")
        assert _events(inputs, 1) == [("confirm", None)]


def test_note_is_one_event_with_the_typed_line(pty):
    master, slave = pty
    inputs = OperatorInput()
    with KeyReader(inputs, stream=slave) as reader:
        os.write(master, "o hand slipd\x7fped é\r".encode())
        got = _events(inputs, 1)
        assert reader.note_text is None
        os.write(master, b"oabc\x1bn")  # escape cancels the note; n is a key again
        assert _events(inputs, 1) == [("start", None)]
    assert got == [("note", "hand slipped é")]


def test_x_calls_the_emergency_handler_at_once_from_the_reader_thread(pty):
    master, slave = pty
    inputs = OperatorInput()
    rec = _Recorder()
    inputs.on_emergency(rec)
    latencies = []
    with KeyReader(inputs, stream=slave):
        for key in (b"x", b"X", b"x"):
            rec.called.clear()
            t0 = time.perf_counter()
            os.write(master, key)
            assert rec.called.wait(1.0)
            latencies.append(rec.calls[-1][2] - t0)
    assert [c[:2] for c in rec.calls] == [("operator pressed x", "operator")] * 3
    assert {c[3] for c in rec.calls} == {"key-reader"}
    assert inputs.drain() == []  # never queued
    assert statistics.median(latencies) < 0.02, latencies


def test_x_stops_mid_note_and_before_keys_sent_with_it(pty):
    master, slave = pty
    inputs = OperatorInput()
    order: list[str] = []
    inputs.on_emergency(lambda reason, source: order.append(f"emergency:{len(inputs.drain())}"))
    with KeyReader(inputs, stream=slave) as reader:
        os.write(master, b"ohand sli")
        deadline = time.monotonic() + 1
        while reader.note_text != "hand sli" and time.monotonic() < deadline:
            time.sleep(0.002)
        os.write(master, b"px")  # x arrives together with a key typed before it
        deadline = time.monotonic() + 1
        while not order and time.monotonic() < deadline:
            time.sleep(0.001)
        assert order == ["emergency:0"]
        assert reader.note_text == "hand slip"  # x is not typed into the note


def test_cbreak_mode_keeps_isig_and_the_terminal_is_restored_after_stop(pty):
    master, slave = pty
    before = termios.tcgetattr(slave)
    reader = KeyReader(OperatorInput(), stream=slave).start()
    during = termios.tcgetattr(slave)
    assert not during[3] & termios.ECHO and not during[3] & termios.ICANON
    assert during[3] & termios.ISIG  # Ctrl-C stays a SIGINT for the orchestrator
    t0 = time.perf_counter()
    reader.stop()
    assert time.perf_counter() - t0 < 0.5
    assert not reader.running
    assert termios.tcgetattr(slave) == before


def test_terminal_restored_when_the_with_block_raises(pty):
    master, slave = pty
    before = termios.tcgetattr(slave)
    with pytest.raises(RuntimeError, match="phase blew up"):
        with KeyReader(OperatorInput(), stream=slave):
            assert termios.tcgetattr(slave) != before
            raise RuntimeError("phase blew up")
    assert termios.tcgetattr(slave) == before


def test_a_failing_emergency_handler_does_not_silence_the_next_x(pty):
    master, slave = pty
    inputs = OperatorInput()
    calls = []

    def handler(reason, source):
        calls.append(reason)
        if len(calls) == 1:
            raise OSError("port gone")

    inputs.on_emergency(handler)
    with KeyReader(inputs, stream=slave) as reader:
        os.write(master, b"x")
        deadline = time.monotonic() + 1
        while not reader.errors and time.monotonic() < deadline:
            time.sleep(0.002)
        os.write(master, b"x")
        deadline = time.monotonic() + 1
        while len(calls) < 2 and time.monotonic() < deadline:
            time.sleep(0.002)
        assert reader.running
    assert len(calls) == 2
    assert isinstance(reader.errors[0], OSError)


def test_reader_ends_on_eof_from_a_pipe():
    r, w = os.pipe()
    inputs = OperatorInput()
    reader = KeyReader(inputs, stream=r).start()  # not a tty: no termios, same keys
    os.write(w, b"e")
    os.close(w)
    assert _events(inputs, 1) == [("end_trial", None)]
    reader._thread.join(1)
    assert not reader.running
    reader.stop()
    os.close(r)


@given(st.text(alphabet=st.characters(blacklist_characters="\x1b"), max_size=40))
def test_decoder_splits_do_not_change_the_keys(text):
    whole = KeyDecoder().feed(text)
    split = KeyDecoder()
    parts = [split.feed(ch) for ch in text]
    assert [k for p in parts for k in p] + split.flush() == whole


@given(st.lists(st.sampled_from(["\x1b[A", "\x1b[B", "\x1b[3~", "a", "\r\n", "\x7f"])))
def test_decoder_handles_sequences_in_any_split(chunks):
    text = "".join(chunks)
    expected = [
        {"\x1b[A": "up", "\x1b[B": "down", "\x1b[3~": "delete", "a": "a", "\r\n": "enter",
         "\x7f": "backspace"}[c]
        for c in chunks
    ]
    dec = KeyDecoder()
    got = [k for ch in text for k in dec.feed(ch)] + dec.flush()
    assert got == expected


def test_lone_escape_becomes_escape_on_flush():
    dec = KeyDecoder()
    assert dec.feed("\x1b") == []
    assert dec.flush() == ["escape"]
    assert dec.feed("\x1bq") == ["escape", "q"]


def test_key_help_always_starts_with_the_emergency_stop():
    assert key_help(["jog", "confirm", "bogus"]) == (
        ("x", "EMERGENCY STOP (opens the hand)"),
        ("[ ] { } ←→↑↓", "jog open/close"),
        ("c/Enter", "confirm"),
    )
    assert "x" not in DEFAULT_KEYMAP and "X" not in DEFAULT_KEYMAP


_CHILD = """
import fcntl, sys, termios, time
fcntl.ioctl(0, termios.TIOCSCTTY, 0)  # the pty becomes our controlling terminal
from orchestrator.operator.inputs import OperatorInput
from orchestrator.operator.keys import KeyReader
KeyReader(OperatorInput()).start()  # sys.stdin; never stopped: atexit must restore
if sys.argv[1] == "raise":
    print("ready", flush=True)
    time.sleep(0.5)  # long enough for the parent to see cbreak mode
    raise RuntimeError("crash in the main thread")
try:
    print("ready", flush=True)
    while True:
        time.sleep(0.01)
except KeyboardInterrupt:
    print("sigint", flush=True)
    raise SystemExit(130)
"""


def _run_child(mode: str, pty_pair, send: bytes | None):
    import subprocess
    import sys

    master, slave = pty_pair
    before = termios.tcgetattr(slave)
    proc = subprocess.Popen(
        [sys.executable, "-c", _CHILD, mode],
        stdin=slave,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        assert proc.stdout.readline() == b"ready\n"
        assert not termios.tcgetattr(slave)[3] & termios.ECHO  # in cbreak while it runs
        if send:
            os.write(master, send)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, out, err, before, termios.tcgetattr(slave)


def test_ctrl_c_in_cbreak_mode_is_sigint_and_atexit_restores_the_terminal(pty):
    code, out, err, before, after = _run_child("wait", pty, b"\x03")
    assert code == 130 and out == b"sigint\n", err
    assert after == before
    assert after[3] & termios.ECHO


def test_a_crash_in_the_main_thread_still_restores_the_terminal(pty):
    code, out, err, before, after = _run_child("raise", pty, None)
    assert code == 1 and b"crash in the main thread" in err
    assert after == before


def test_phase_keymaps_take_each_phase_s_own_steps_and_the_defaults_for_the_rest():
    protocol = parse_text("""\
name: k
phases:
  - {kind: calibrate_q0, mode: manual, coarse_step: 700, fine_step: 70, q_limit: 15000}
  - {kind: delay_preference, controller: C1, min_s: 0.0, max_s: 0.3, step_s: 0.02, start_s: 0.1}
  - {kind: user_study, controllers: [C2], repetitions: 1, order: fixed, max_trial_s: 60}
""")
    maps = phase_keymaps(protocol)
    assert set(maps) == {"calibrate_q0", "delay_preference"}  # the study keeps DEFAULT_KEYMAP
    calibrate, delay = maps["calibrate_q0"], maps["delay_preference"]
    assert (calibrate["]"], calibrate["{"], calibrate["+"]) == (
        ("jog", 700), ("jog", -70), DEFAULT_KEYMAP["+"])
    assert (delay["]"], delay["-"]) == (DEFAULT_KEYMAP["]"], ("delay", -0.02))


def test_the_panels_key_line_comes_from_the_one_key_table():
    from orchestrator.operator.keys import KEY_HELP
    from orchestrator.operator.panel_state import keys_for

    table = set(KEY_HELP.values())
    for sub in ("ready", "suspended", None):
        line = keys_for(sub, None, None)
        assert line[0] == KEY_HELP["emergency"] and set(line) <= table, (sub, line)
