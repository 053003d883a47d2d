"""The guardian process on its own: what it imports, the bytes it sends, the record it keeps,
the bound the protocol gives it, and a dry run's emulated hand getting its real bytes."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from hardware.guardian_record import (
    CAUSE_SILENT,
    RECORD_NAME,
    read_guardian_record,
    write_guardian_record,
)
from hardware.qb import codec
from hardware.qb.wiretap import read_tap
from hardware.sim.standalone import standalone_hand
from orchestrator.control.clock import MonotonicClock, VirtualClock
from orchestrator.control.guardian_link import (
    VIRTUAL_BOUND_S,
    GuardianLink,
    bound_for,
    frozen_reason,
)

ROOT = Path(__file__).resolve().parents[1]
OPEN = codec.set_inputs(0, 0, 1)
# what may load besides the standard library: the guardian and its record, and the
# packaging's own import hooks of an editable install (no device's codec: it gets bytes)
OURS = {"hardware", "hardware.guardian", "hardware.guardian_record"}


def _imports(*args: str) -> tuple[subprocess.CompletedProcess[str], set[str]]:
    out = subprocess.run([sys.executable, "-X", "importtime", *args], capture_output=True,
                         text=True, cwd=ROOT, timeout=60)
    loaded = {line.split("|")[-1].strip() for line in out.stderr.splitlines()
              if line.startswith("import time:") and "|" in line}
    return out, loaded - {"imported package"}


def test_the_guardian_imports_only_the_standard_library_and_no_device_codec():
    out, loaded = _imports("-m", "hardware.guardian")
    assert out.returncode == 2 and "usage" in out.stderr  # no settings: refused, one line
    _, startup = _imports("-c", "pass")  # this interpreter's own site hooks, before any of ours
    added = loaded - startup
    # (copy.py probes for Jython's org.python.core: an attempt that finds nothing)
    foreign = {m for m in added if m.split(".")[0] not in sys.stdlib_module_names
               and m not in OURS and importlib.util.find_spec(m.split(".")[0]) is not None}
    assert foreign == set(), foreign
    assert not any(m.startswith(("hardware.qb", "hardware.fsr")) for m in added)
    assert not {"numpy", "rich", "serial", "orchestrator", "transitions", "yaml"} & loaded


@pytest.mark.parametrize("frame", [codec.set_inputs(9500, 0, 1), codec.get_curr_and_meas(1),
                                   codec.encode(codec.CMD_GET_PARAM_LIST, bytes(126), 1)],
                         ids=["set_inputs", "get_curr_and_meas", "longest_frame"])
def test_the_open_command_is_obeyed_after_a_frame_cut_off_at_any_byte(frame):
    for cut in range(len(frame)):
        hand = standalone_hand(1, 19000, None)
        hand.feed(codec.activate(True, 1) + codec.set_inputs(9000, 0, 1))
        assert hand.refs[0] == 9000
        hand.feed(frame[:cut] + codec.open_burst(1))  # the run died after ``cut`` bytes
        assert hand.refs[0] == 0, f"cut after {cut} bytes of {frame.hex(' ')}"


def test_without_the_resync_run_a_cut_frame_swallows_the_open_command():
    hand = standalone_hand(1, 19000, None)
    hand.feed(codec.activate(True, 1) + codec.set_inputs(9000, 0, 1))
    hand.feed(codec.set_inputs(9500, 0, 1)[:4] + OPEN)  # why RESYNC is there
    assert hand.refs[0] == 9000
    assert codec.RESYNC == bytes(codec.MAX_LEN)


def test_the_record_is_written_whole_keeps_earlier_runs_and_reads_none_when_absent(tmp_path):
    assert read_guardian_record(tmp_path) is None
    (tmp_path / RECORD_NAME).write_text("{not json")
    assert read_guardian_record(tmp_path) is None
    first = {"acted": True, "cause": CAUSE_SILENT, "silence_ms": 151.0, "guardian_pid": 1,
             "opened_at_wall": "2026-01-01T00:00:00.000000Z", "opens_sent": 3, "main_pid": 9}
    write_guardian_record(tmp_path, first)
    write_guardian_record(tmp_path, {**first, "guardian_pid": 2, "opens_sent": 5})
    got = read_guardian_record(tmp_path)
    assert got is not None and got["guardian_pid"] == 2 and got["earlier"] == [first]
    assert [p.name for p in tmp_path.iterdir()] == [RECORD_NAME]  # no temp file left


def test_a_virtual_clock_run_gets_the_long_bound_and_a_real_one_the_protocols():
    assert bound_for(MonotonicClock(), 0.15) == 0.15
    assert bound_for(VirtualClock(), 0.15) == VIRTUAL_BOUND_S
    assert frozen_reason(2004.6) == "frozen for 2005 ms; the guardian opened the hand"


def test_guardian_timeout_above_the_sensor_watchdog_is_refused_where_it_is_written(tmp_path):
    from orchestrator.protocol import ProtocolError, load_protocol

    path = tmp_path / "p.yaml"
    path.write_text("name: g\nsafety:\n  sensor_watchdog_s: 0.2\n  guardian_timeout_s: 0.3\n"
                    "phases:\n  - {kind: step, levels: [3000], hold_s: 1, repeats: 1}\n")
    with pytest.raises(ProtocolError) as err:
        load_protocol(path)
    [problem] = err.value.problems
    assert (problem.line, problem.col) == (4, 23)
    assert "guardian_timeout_s 0.3 s is longer than safety.sensor_watchdog_s 0.2 s" in (
        problem.message) and "allowed: at most 0.2 s" in problem.message
    path.write_text("name: g\nsafety:\n  sensor_watchdog_s: 0.1\n"
                    "phases:\n  - {kind: step, levels: [3000], hold_s: 1, repeats: 1}\n")
    assert load_protocol(path).safety.guardian_timeout_s == 0.1  # left out: never above it


def test_a_silent_loop_gets_the_open_command_as_real_bytes_on_the_emulated_hand(tmp_path):
    """The in-process hand of a dry run (qbsim://): the guardian's bytes reach the emulated
    device through the port's pipe, and the tap sees them arrive."""
    from hardware.qb.driver import SoftHand
    from hardware.urls import register

    register()
    tap = tmp_path / "hand.tap"
    url = f"qbsim://?id=1&wiretap={tap}"
    hand = SoftHand(url, clock=MonotonicClock())
    hand.connect()
    hand.activate()
    hand.set_reference(9000)
    device = hand._ser.emulator  # type: ignore[union-attr]
    assert device.refs[0] == 9000
    troubles: list[tuple[str, str]] = []
    came = threading.Event()
    link = GuardianLink.start(hand_fd=hand.guardian_fd(), open_first=codec.open_burst(1),
                              open_repeat=OPEN, session_dir=tmp_path,
                              timeout_s=0.15, clock=MonotonicClock(), port=url,
                              on_trouble=lambda why, ev: (troubles.append((why, ev)),
                                                          came.set()))
    try:
        loop = SimpleNamespace(beat=None)
        t_armed = time.monotonic_ns()
        link.arm(loop, link.on_trouble)
        assert loop.beat == link.beat
        assert came.wait(5.0)  # no beat after arming: the guardian acts and says so
        deadline = time.monotonic() + 5
        while device.refs[0] != 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert device.refs[0] == 0
        opens = [ns for ns, f in read_tap(tap) if f == OPEN and ns > t_armed]
        assert opens and (opens[0] - t_armed) / 1e6 >= 150.0
        [(why, event)] = troubles
        assert event == "guardian_opened" and why.endswith("; the guardian opened the hand")
        record = read_guardian_record(tmp_path)
        assert record is not None and record["cause"] == CAUSE_SILENT
        assert record["main_pid"] == os.getpid() and record["silence_ms"] >= 150.0
    finally:
        link.close()
        hand.close()
    assert link.proc.returncode == 0


def test_every_dry_run_is_guarded(tmp_path):
    out = subprocess.run([sys.executable, "-m", "orchestrator", "dry-run",
                          str(ROOT / "protocols" / "step.yaml"), "--participant", "P01",
                          "--sessions", str(tmp_path), "--quiet"],
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    folder = Path(out.stdout.strip().splitlines()[-1])
    import json

    events = [json.loads(line) for line in (folder / "journal.jsonl").read_text().splitlines()]
    names = [e["event"] for e in events]
    started = events[names.index("guardian_started")]
    assert started["timeout_s"] == VIRTUAL_BOUND_S
    assert names.index("guardian_started") < names.index("run_started")
    assert "guardian_disarmed" in names and read_guardian_record(folder) is None
