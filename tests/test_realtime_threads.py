"""Under ``--rt`` the loop thread really is SCHED_FIFO at PRIO, the key and sensor readers at or
above it, the display at normal priority -- read back from the kernel by native thread id --
and no garbage collection runs inside a tick."""

from __future__ import annotations

import gc
import json
import os
import threading

import pytest

from orchestrator.control import realtime as rt
from tests.realtime_drive import PRIO, realtime_dry_run, skip_without_fifo, step_protocol


def _policy(tid: int | None) -> tuple[int, int] | None:
    if tid is None:
        return None
    return os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority


def test_rt_puts_loop_fifo_readers_at_or_above_and_display_normal(tmp_path):
    skip_without_fifo()
    seen: dict[str, object] = {}

    def probe(orch, rec):
        if seen:
            return
        threads = {t.name: t.native_id for t in threading.enumerate()}
        reader = orch.board.reader_thread
        seen["loop"] = _policy(threading.get_native_id())
        seen["key_reader"] = _policy(threads.get("key-reader"))
        seen["sensor_reader"] = _policy(reader.native_id if reader else None)
        seen["display"] = _policy(threads.get("display"))
        seen["gc_enabled"] = gc.isenabled()

    outcome = realtime_dry_run(tmp_path, step_protocol(tmp_path, 0.2), probe)
    assert outcome.status == "completed", outcome.reason
    assert seen["loop"] == (os.SCHED_FIFO, PRIO)
    for reader in ("key_reader", "sensor_reader"):
        assert seen[reader] is not None, f"no {reader} thread during the run"
        policy, prio = seen[reader]
        assert policy == os.SCHED_FIFO and prio >= PRIO, (reader, seen[reader])
    assert seen["display"] == (os.SCHED_OTHER, 0)
    assert seen["gc_enabled"] is False
    # the manifest records what the kernel granted, per thread
    m = json.loads((outcome.session_path / "manifest.json").read_text())
    granted = m["realtime"]["granted"]["threads"]
    assert granted["loop"]["policy"] == "SCHED_FIFO" and granted["loop"]["priority"] == PRIO
    assert granted["key_reader"]["priority"] >= PRIO
    assert granted["sensor_reader"]["priority"] >= PRIO
    assert granted["display"]["policy"] == "SCHED_OTHER"
    # and everything is undone after the run
    assert _policy(threading.get_native_id()) == (os.SCHED_OTHER, 0)
    assert gc.isenabled()


def _no_collection_inside_a_tick(tmp_path, seconds: float) -> None:
    skip_without_fifo()
    loops = []
    inside, outside = [], []

    def probe(orch, rec):
        if not loops:
            loops.append(orch.loop)

    def on_gc(phase, info):
        if phase == "start" and loops:
            (inside if loops[0].in_tick else outside).append(info["generation"])

    gc.callbacks.append(on_gc)
    try:
        outcome = realtime_dry_run(tmp_path, step_protocol(tmp_path, seconds / 4, repeats=2),
                                   probe)
    finally:
        gc.callbacks.remove(on_gc)
    assert outcome.status == "completed", outcome.reason
    assert inside == [], f"{len(inside)} collections inside a tick (generations {inside[:10]})"
    journal = [json.loads(line) for line in
               (outcome.session_path / "journal.jsonl").read_text().splitlines()]
    logged = [e for e in journal if e["event"] == "gc_collect"]
    assert logged, "no collection journaled: garbage piled up for the whole run"
    assert all(e["duration_ms"] >= 0 and e["where"] in ("slack", "between trials")
               for e in logged)
    assert any(e["where"] == "between trials" for e in logged)
    # the journal counts each collection the loop ran (the callback saw them all, outside)
    assert len(outside) >= len(logged)


def test_no_gc_collection_inside_a_tick_short(tmp_path):
    _no_collection_inside_a_tick(tmp_path, 4.0)


@pytest.mark.slow
def test_no_gc_collection_inside_a_tick_in_a_60_second_realtime_run(tmp_path):
    _no_collection_inside_a_tick(tmp_path, 60.0)


def test_memory_lock_is_granted_and_released(tmp_path):
    skip_without_fifo()
    if rt.memlock_problem():
        pytest.skip(f"this OS forbids locking memory here: {rt.memlock_problem()}")
    locked = []

    def probe(orch, rec):
        if not locked:
            status = open("/proc/self/status").read()
            locked.append(int(status.split("VmLck:")[1].split()[0]))

    outcome = realtime_dry_run(tmp_path, step_protocol(tmp_path, 0.2), probe, lock_memory=True)
    assert outcome.status == "completed", outcome.reason
    assert locked[0] > 0
    after = int(open("/proc/self/status").read().split("VmLck:")[1].split()[0])
    assert after == 0
    m = json.loads((outcome.session_path / "manifest.json").read_text())
    assert m["realtime"]["granted"]["memory_locked"] is True


def test_a_priority_lost_after_the_check_aborts_the_run_with_the_hand_open(tmp_path,
                                                                            monkeypatch):
    skip_without_fifo()

    def refuse(tid, prio):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(rt, "set_fifo", refuse)  # granted at the check, refused at the start
    outcome = realtime_dry_run(tmp_path, step_protocol(tmp_path, 0.2), lambda o, r: None)
    assert outcome.status == "aborted" and outcome.exit_code == 1
    assert "real-time not granted" in outcome.reason
    m = json.loads((outcome.session_path / "manifest.json").read_text())
    assert m["hand_opened"] is True
    assert m["realtime"]["granted"]["problems"]
