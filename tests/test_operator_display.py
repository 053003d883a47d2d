"""The live panel: it fits 80x24, shows the values that matter, and never holds up the loop."""

from __future__ import annotations

import dataclasses
import io
import math
import os
import threading
import time

import pytest
from rich.console import Console

from orchestrator.operator.display import (
    BODY_LINES,
    LiveDisplay,
    plain_line,
    render,
    sample_snapshot,
)
from orchestrator.operator.inputs import OperatorInput
from orchestrator.operator.keys import KeyReader, key_help
from orchestrator.operator.prompts import Questionnaire
from orchestrator.operator.snapshot import Snapshot, SnapshotBox


def _text(renderable, width=80) -> list[str]:
    console = Console(record=True, width=width, file=io.StringIO(), color_system=None)
    console.print(renderable)
    return console.export_text().rstrip("\n").split("\n")


def _questionnaire_snapshot() -> Snapshot:
    q = Questionnaire()
    q.answer(6)
    q.answer(2)
    return dataclasses.replace(
        sample_snapshot(),
        state_path=("user_study", "trial 7/15", "C4", "questionnaire"),
        prompt=q.text(),
        answers=q.answers,
        keys=key_help(["answer", "correct", "note"]),
        message="Q1 and Q2 answered",
    )


REPRESENTATIVE = {
    "idle": Snapshot(),
    "mid-handshake": sample_snapshot(),
    "questionnaire": _questionnaire_snapshot(),
    "aborted": Snapshot(t=12.5, status="aborted", message="operator pressed x"),
    "crowded": dataclasses.replace(
        sample_snapshot(),
        state_path=("a_very_long_phase_name_" * 3, "trial 123/456", "custom_controller", "hold"),
        warnings=tuple(f"warning number {i} about something long" for i in range(8)),
        prompt="line one of a very long prompt " * 5 + "\nline two\nline three\nline four",
        answers=(1, 2, 3, 4, 5, 6, 7, None, None, None),
        keys=tuple((f"k{i}", f"does thing number {i}") for i in range(20)),
        message="a message " * 20,
        late_ticks=123456,
        dropped_frames=99,
        corrupt_frames=7,
        F_h=1234.5,
        q_ref=19000,
    ),
}


@pytest.mark.parametrize("name", sorted(REPRESENTATIVE))
def test_panel_fits_80_by_24_whatever_the_snapshot_holds(name):
    lines = _text(render(REPRESENTATIVE[name]))
    assert len(lines) == BODY_LINES + 2 <= 24
    assert max(len(line) for line in lines) <= 80
    assert all(len(line) == 80 for line in lines)  # a fixed frame: nothing jumps


def test_panel_shows_the_state_path_values_and_time():
    text = "\n".join(_text(render(sample_snapshot())))
    s = sample_snapshot()
    assert "study › trial 7/15 › C4 › handshaking" in text
    assert f"F_h  {s.F_h:4.1f} N" in text
    assert f"target F_r  {s.F_r:4.1f} N" in text
    assert "q_ref 10870" in text and "q_output 10690" in text
    assert "● contact" in text and "handshakes 4" in text
    assert "elapsed 0:47.0" in text and "remaining 1:13.0" in text
    assert "━" in text  # the progress bar of a timed phase
    assert "late ticks 2" in text and "F_h near its limit" in text
    assert "EMERGENCY STOP" in text and "end trial" in text


def test_untimed_phase_has_no_progress_bar():
    s = dataclasses.replace(sample_snapshot(), phase_total_s=None, contact=False, F_r=None)
    text = "\n".join(_text(render(s)))
    assert "untimed" in text and "remaining" not in text
    assert "○ no contact" in text
    assert "target F_r    —" in text


def test_questionnaire_prompt_and_answers_so_far_are_shown():
    text = "\n".join(_text(render(_questionnaire_snapshot())))
    assert "Q3 (3/5): Responsiveness of the robot" in text
    assert "1 = not responsive at all … 7 = very responsive" in text
    assert "Q1 6  Q2 2  Q3 _  Q4 _  Q5 _" in text
    assert "0-9" in text and "Bksp" in text


def test_emergency_key_is_listed_even_when_the_snapshot_forgets_it():
    text = "\n".join(_text(render(Snapshot(keys=(("e", "end trial"),)))))
    assert " x  EMERGENCY STOP" in text


def _plot_rows(s: Snapshot) -> list[str]:
    lines = _text(render(s))
    start = next(i for i, line in enumerate(lines) if "last 5 s" in line) + 1
    return [line[8:-2] for line in lines[start : start + 6]]


def test_trace_plot_puts_a_constant_force_on_its_row():
    trace = tuple((t / 100, 25.0, 0.0) for t in range(600))  # F_h at the top, F_r at 0
    rows = _plot_rows(Snapshot(t=6.0, trace=trace))
    assert set(rows[0].strip()) == {"•"}
    assert set(rows[-1].strip()) == {"─"}
    assert all(not r.strip() for r in rows[1:-1])


def test_trace_plot_shows_only_the_last_seconds_and_skips_missing_f_r():
    old = tuple((t / 100, 25.0, math.nan) for t in range(0, 1000))  # 0..10 s at the top
    new = tuple((10 + t / 100, 0.0, math.nan) for t in range(1, 600))  # then 0 N for 6 s
    rows = _plot_rows(Snapshot(t=16.0, trace=old + new))
    assert not rows[0].strip()  # the 25 N part is older than 5 s
    assert set(rows[-1].strip()) == {"•"}
    assert "─" not in "".join(rows)


def test_plain_line_has_the_key_values():
    line = plain_line(_questionnaire_snapshot())
    assert "user_study > trial 7/15 > C4 > questionnaire" in line
    assert "contact=1 handshakes=4" in line
    assert "answers=6,2,-,-,-" in line
    assert "\n" not in line


class _Blocking:
    """A renderer that freezes until released, like a terminal that stopped reading."""

    def __init__(self) -> None:
        self.entered = threading.Event()
        self.release = threading.Event()

    def __call__(self, snapshot: Snapshot):
        self.entered.set()
        self.release.wait(10)
        return render(snapshot)


def _write_at_rate(box: SnapshotBox, rate_hz: float, duration_s: float) -> list[float]:
    """Publish snapshots at absolute deadlines; return each tick's lateness (s)."""
    period = 1 / rate_hz
    t0 = time.perf_counter()
    late = []
    for k in range(int(duration_s * rate_hz)):
        deadline = t0 + k * period
        while time.perf_counter() < deadline:
            time.sleep(min(period / 4, max(0.0, deadline - time.perf_counter())))
        late.append(time.perf_counter() - deadline)
        box.value = Snapshot(t=k * period, F_h=float(k % 30))
    return late


def test_a_frozen_renderer_never_delays_the_writer():
    box = SnapshotBox()
    blocking = _Blocking()
    console = Console(file=io.StringIO(), force_terminal=True, width=80, height=24)
    display = LiveDisplay(box, console=console, renderer=blocking, refresh_hz=50).start()
    try:
        assert blocking.entered.wait(2)
        t0 = time.perf_counter()
        late = _write_at_rate(box, rate_hz=500, duration_s=0.3)
        elapsed = time.perf_counter() - t0
        assert elapsed < 0.3 + 0.1
        assert sorted(late)[len(late) // 2] < 0.002  # the median tick is on time
        t_stop = time.perf_counter()
        assert display.stop(timeout_s=0.2) is False  # still stuck, but stop() came back
        assert time.perf_counter() - t_stop < 0.5
    finally:
        blocking.release.set()


def test_live_mode_redraws_at_its_rate_and_shows_the_last_snapshot_on_stop():
    box = SnapshotBox()
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=80, height=24)
    display = LiveDisplay(box, console=console, refresh_hz=50).start()
    assert not display.plain
    for k in range(30):
        box.value = Snapshot(t=k * 0.01, state_path=("step", f"trial {k}/30"))
        time.sleep(0.01)
    box.value = Snapshot(t=1.0, status="completed", message="all done")
    assert display.stop()
    assert display.error is None
    assert 3 <= display.frames <= 32
    assert "all done" in out.getvalue()


def test_plain_lines_when_stdout_is_not_a_terminal():
    box = SnapshotBox()
    out = io.StringIO()
    display = LiveDisplay(box, console=Console(file=out, width=200), refresh_hz=100)
    assert display.plain
    display.start()
    for k in range(40):  # 40 snapshots, 2 s of run time, one state change at 1.0 s
        phase = "waiting" if k < 20 else "handshaking"
        box.value = Snapshot(t=k * 0.05, state_path=("user_study", "trial 1/15", phase))
        time.sleep(0.005)
    time.sleep(0.03)
    box.value = Snapshot(t=2.0, status="aborted", message="operator pressed x")
    assert display.stop()
    lines = out.getvalue().splitlines()
    assert "\x1b" not in out.getvalue()  # no escape codes in a log
    assert 3 <= len(lines) <= 6, lines  # state changes and about one line per second
    assert any("handshaking" in line for line in lines)
    assert lines[-1].endswith("operator pressed x")
    assert "[aborted]" in lines[-1]


def test_a_raising_renderer_is_recorded_not_propagated():
    def broken(snapshot):
        raise ZeroDivisionError("bad frame")

    console = Console(file=io.StringIO(), force_terminal=True, width=80)
    display = LiveDisplay(SnapshotBox(), console=console, renderer=broken).start()
    time.sleep(0.05)
    assert display.stop()
    assert isinstance(display.error, ZeroDivisionError)


def test_x_acts_within_20_ms_while_the_display_is_frozen():
    box = SnapshotBox()
    blocking = _Blocking()
    console = Console(file=io.StringIO(), force_terminal=True, width=80, height=24)
    inputs = OperatorInput()
    pressed = threading.Event()
    when: list[float] = []
    inputs.on_emergency(lambda reason, source: (when.append(time.perf_counter()), pressed.set()))
    master, slave = os.openpty()
    display = LiveDisplay(box, console=console, renderer=blocking).start()
    try:
        assert blocking.entered.wait(2)
        with KeyReader(inputs, stream=slave):
            t0 = time.perf_counter()
            os.write(master, b"x")
            assert pressed.wait(1)
        assert when[0] - t0 < 0.02
    finally:
        blocking.release.set()
        display.stop()
        os.close(master)
        os.close(slave)


def test_a_note_being_typed_is_echoed_on_the_panel():
    master, slave = os.openpty()
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=80, height=24)
    box = SnapshotBox()
    box.value = sample_snapshot()
    inputs = OperatorInput()
    try:
        with KeyReader(inputs, stream=slave) as reader:
            display = LiveDisplay(box, console=console, refresh_hz=100, note_text=lambda: (
                reader.note_text
            )).start()
            os.write(master, b"ohand slipped")
            deadline = time.monotonic() + 2
            while "hand slipped" not in out.getvalue() and time.monotonic() < deadline:
                time.sleep(0.01)
            os.write(master, b"\r")
            deadline = time.monotonic() + 2
            while not (events := inputs.drain()) and time.monotonic() < deadline:
                time.sleep(0.01)
            assert display.stop()
    finally:
        os.close(master)
        os.close(slave)
    assert "note: hand slipped" in out.getvalue()
    assert [(e.kind, e.value) for e in events] == [("note", "hand slipped")]
