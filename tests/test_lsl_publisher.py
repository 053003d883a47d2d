"""The LSL publisher runs in a child process fed through shared-memory rings: records cross in
order and exactly, a full ring drops and counts instead of waiting, a long journal line
arrives whole, and a publisher that is killed, stopped or sent Ctrl-C never delays or stops
the run (it is journaled)."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from orchestrator.control.clock import VirtualClock
from orchestrator.lab import lsl as lsl_module
from orchestrator.lab import lsl_publisher as pub
from orchestrator.lab.lsl import LabStreams
from orchestrator.lab.options import LabOptions, compose, lab_streams
from orchestrator.lab.ring import Ring
from orchestrator.run.launch import prepare_new
from orchestrator.simulation.rig import SimRunOptions, build_sim_rig, run_prepared
from tests.lsl_support import lsl_environment, pylsl_or_skip, short_protocol


@pytest.fixture
def pylsl(tmp_path: Path):
    os.environ.setdefault("LSLAPICFG", lsl_environment(tmp_path)["LSLAPICFG"])
    return pylsl_or_skip()


def _tick(i: int) -> tuple:
    return (i * 0.01, i % 2, 1.5 + i, 2.25, 3.125, 6.875, 8000 + i, 7990 + i, 40 + i)


def _read_in_a_spawned_process(ring: Ring, n: int, out: multiprocessing.Queue) -> None:
    got = []
    deadline = time.monotonic() + 20
    while len(got) < n and time.monotonic() < deadline:
        got.extend(ring.take().tolist())
        time.sleep(0.001)
    ring.close()
    out.put(got)


def test_ring_records_cross_to_another_process_exactly_and_in_order_across_the_wrap():
    ring = Ring(pub.TICK, 16, complete=pub.tick_complete)
    ctx = multiprocessing.get_context("spawn")  # attaches by the block's name
    out = ctx.Queue()
    reader = ctx.Process(target=_read_in_a_spawned_process, args=(ring, 200, out))
    reader.start()
    sent = 0
    while sent < 200:
        if ring.offer(_tick(sent)):
            sent += 1
        else:
            ring.dropped -= 1  # the reader is behind: offer again (a test of order, not loss)
            time.sleep(0.0005)
    got = out.get(timeout=30)
    reader.join(10)
    ring.close()
    assert got == [(*_tick(i), i * 0.01) for i in range(200)]  # t_sample defaults to t


def test_a_full_ring_drops_and_counts_instead_of_waiting():
    ring = Ring(pub.TICK, 4)
    assert all(ring.offer((*_tick(i), 0.5)) for i in range(4))
    assert not ring.offer((*_tick(4), 0.5)) and ring.dropped == 1
    assert not ring.offer_all([(0.0,) * 10] * 2) and ring.dropped == 3
    first = ring.take()
    assert [float(x) for x in first["t"]] == [0.0, 0.01, 0.02, 0.03]
    assert ring.offer_all([(*_tick(i), 0.5) for i in range(5, 9)])  # the wrap
    assert list(ring.take()["q_ref"]) == [8005, 8006, 8007, 8008]
    ring.close()


def test_a_tick_given_its_sample_time_stamps_the_sensors_with_it():
    ring = Ring(pub.TICK, 4, complete=pub.tick_complete)
    ring.offer((*_tick(1), 0.004))
    ring.offer(_tick(2))
    assert list(ring.take()["t_sample"]) == [0.004, 0.02]
    ring.close()


def _prepared(tmp_path: Path):
    protocol, _prefix = short_protocol(tmp_path)
    clock = VirtualClock()
    return prepare_new(protocol, "sim01", tmp_path / "s", clock, mode="dry-run"), clock


def test_a_long_journal_line_arrives_whole_and_in_order(tmp_path, pylsl):
    prepared, clock = _prepared(tmp_path)
    streams = LabStreams(pylsl, prepared.session, prepared.protocol, clock,
                         prefix=f"p{os.getpid()}x{time.monotonic_ns() % 10**6}")
    streams.open()
    (info,) = pylsl.resolve_byprop("name", streams.ids.name("markers"), 1, 10)
    inlet = pylsl.StreamInlet(info, processing_flags=0)
    inlet.open_stream(timeout=10)
    streams.start_markers()
    notes = ["short", "é" * 3000, "x" * pub.MARKER_TEXT, "last"]
    for note in notes:
        prepared.session.journal("operator", "note", text=note)
    got: list[dict] = []
    deadline = time.monotonic() + 10
    while len(got) < 1 + len(notes) and time.monotonic() < deadline:
        samples, _ = inlet.pull_chunk(timeout=0.2)
        got.extend(json.loads(s[0]) for s in samples)
    streams.close()
    assert got[0]["event"] == "lsl_started"
    assert [m["text"] for m in got[1:]] == notes


def _run_with(tmp_path: Path, act) -> tuple[object, list[dict], float]:
    """A virtual-clock dry run with --lsl; ``act(publisher pid)`` is called on tick 100."""
    prepared, clock = _prepared(tmp_path)
    args = SimRunOptions(quiet=True, sessions=tmp_path / "s")
    lab_options = LabOptions(lsl=True, wait_s=0.0)
    rig = build_sim_rig(prepared, clock)
    with lab_streams(lab_options, prepared, clock, "dry-run") as lab:
        streams = lab.__self__

        @contextmanager
        def at_tick_100(orch):
            inner = orch.loop.on_tick
            n = [0]

            def tick(rec):
                n[0] += 1
                if n[0] == 100:
                    act(streams._proc.pid)
                inner(rec)

            orch.loop.on_tick = tick
            yield

        started = time.monotonic()
        outcome = run_prepared(prepared, rig, clock, args, lab=compose(at_tick_100, lab))
        took = time.monotonic() - started
    path = prepared.session.path
    journal = [json.loads(x) for x in (path / "journal.jsonl").read_text().splitlines()]
    return outcome, journal, took


def _rows(tmp_path: Path) -> int:
    return sum(len(f.read_text().splitlines()) - 1
               for f in (tmp_path / "s").glob("*/*/[0-9][0-9]-*.csv"))


def test_a_killed_publisher_is_journaled_and_the_run_completes(tmp_path, pylsl):
    outcome, journal, _ = _run_with(tmp_path, lambda pid: os.kill(pid, signal.SIGKILL))
    assert outcome.exit_code == 0 and outcome.status == "completed"
    (failed,) = [e for e in journal if e["event"] == "lsl_failed"]
    assert failed["stream"] == "LSL publisher process"
    assert "killed by signal 9" in failed["error"] and "the run goes on" in failed["effect"]
    closed = next(e for e in journal if e["event"] == "lsl_closed")
    assert closed["failures"] == ["LSL publisher process: " + failed["error"]]
    assert next(e for e in journal if e["event"] == "run_ended")["hand_opened"]


def test_a_stopped_publisher_delays_neither_the_run_nor_its_end(tmp_path, pylsl, monkeypatch):
    monkeypatch.setattr(lsl_module, "CLOSE_TIMEOUT_S", 0.5)
    outcome, journal, took = _run_with(tmp_path, lambda pid: os.kill(pid, signal.SIGSTOP))
    assert outcome.exit_code == 0 and outcome.status == "completed"
    (failed,) = [e for e in journal if e["event"] == "lsl_failed"]
    assert "did not finish in 0.5 s" in failed["error"]
    assert took < 30


def test_ctrl_c_and_ctrl_z_do_not_reach_the_publisher(tmp_path, pylsl):
    outcome, journal, _ = _run_with(tmp_path, lambda pid: [os.kill(pid, signal.SIGINT),
                                                           os.kill(pid, signal.SIGTSTP)])
    assert outcome.exit_code == 0
    assert not [e for e in journal if e["event"] == "lsl_failed"]
    closed = next(e for e in journal if e["event"] == "lsl_closed")
    assert closed["failures"] == [] and closed["dropped"] == 0
    assert closed["hand_samples"] == closed["sensors_samples"] == _rows(tmp_path) > 0
