"""--lsl-listen writes another LSL stream's markers into journal.jsonl with both clocks; the
streams' source ids stay the same when an interrupted session is resumed (LabRecorder
reconnects)."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest

from orchestrator.cli import main
from orchestrator.control.clock import VirtualClock
from orchestrator.lab.options import lab_streams
from orchestrator.launch import prepare_new
from orchestrator.simrig import build_sim_rig, run_prepared
from orchestrator.simulation.operator import SimulatedOperator
from tests.lsl_support import lsl_environment, pylsl_or_skip, short_protocol

SENDER = """
import json, sys, time, pylsl
info = pylsl.StreamInfo(sys.argv[1], "Markers", 1, 0, "string", "mocap-trigger-1")
out = pylsl.StreamOutlet(info)
end = time.monotonic() + 60
while not out.have_consumers() and time.monotonic() < end:
    time.sleep(0.01)
sent = []
for k in range(20):
    ts = pylsl.local_clock()
    out.push_sample([f"trigger-{k}"], ts)
    sent.append([f"trigger-{k}", ts])
    time.sleep(0.05)
time.sleep(1.0)
print(json.dumps(sent), flush=True)
"""


def _journal(session: Path) -> list[dict]:
    return [json.loads(x) for x in (session / "journal.jsonl").read_text().splitlines()]


def test_external_markers_reach_the_journal_with_both_clocks(tmp_path: Path) -> None:
    pylsl_or_skip()
    env = lsl_environment(tmp_path)
    protocol, _ = short_protocol(tmp_path)
    name = f"mocap{uuid.uuid4().hex[:8]}"
    sender = subprocess.Popen([sys.executable, "-c", SENDER, name], env=env,
                              stdout=subprocess.PIPE, text=True)
    run = subprocess.run(
        [sys.executable, "-m", "orchestrator", "dry-run", str(protocol), "--realtime",
         "--sessions", str(tmp_path / "s"), "--quiet", "--lsl-listen", name],
        env=env, capture_output=True, text=True, timeout=90, stdin=subprocess.DEVNULL)
    sent = json.loads(sender.communicate(timeout=60)[0])
    assert run.returncode == 0, run.stderr
    (session,) = (tmp_path / "s").glob("*/*")
    journal = _journal(session)
    base = next(e for e in journal if e["event"] == "lsl_listening")
    got = [e for e in journal if e["event"] == "external_marker"]
    assert [[e["marker"], e["lsl_time"]] for e in got] == sent  # all, in order, sender's stamp
    for e in got:
        assert e["source"] == "lsl" and e["stream"] == name
        assert e["source_id"] == "mocap-trigger-1"
        assert abs(e["lsl_time_local"] - e["lsl_time"]) < 1e-3  # one host: no real offset
        assert e["session_t"] == pytest.approx(e["lsl_time_local"] - base["lsl_offset_s"])
    # once the listener is connected (its first time_correction takes a moment, markers wait
    # in the inlet meanwhile) a marker is journaled within a few ticks of the session time
    # it maps to
    lag = np.array([e["t"] - e["session_t"] for e in got])
    assert (lag > -1e-3).all()
    live = [e["t"] - e["session_t"] for e in got if e["session_t"] > got[0]["t"]]
    assert len(live) >= 5 and max(live) < 0.05


class _StopsInTrial2(SimulatedOperator):
    def on_tick(self, orch, rec) -> None:
        if orch.plan is not None and orch.plan.index == 2 and orch.handler is not None:
            orch.inputs.emergency("operator pressed x", "operator")
        super().on_tick(orch, rec)


def test_source_ids_survive_a_resume(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("LSLAPICFG", lsl_environment(tmp_path)["LSLAPICFG"])
    pylsl_or_skip()
    protocol, prefix = short_protocol(tmp_path)
    clock = VirtualClock()
    args = argparse.Namespace(lsl=True, lsl_listen=[], lsl_wait=0.0, sessions=tmp_path / "s",
                              quiet=True, realtime=False)
    prepared = prepare_new(protocol, "sim01", tmp_path / "s", clock, mode="dry-run")
    with lab_streams(args, prepared, clock, "dry-run") as lab:
        rig = build_sim_rig(prepared, clock)
        outcome = run_prepared(prepared, rig, clock, args,
                               agent=_StopsInTrial2(rig.participant), lab=lab)
    assert outcome.exit_code == 3
    session = prepared.session.path
    assert main(["resume", str(session), "--dry-run", "--quiet", "--lsl"]) == 0
    started = [e for e in _journal(session) if e["event"] == "lsl_started"]
    assert len(started) == 2
    assert started[0]["source_ids"] == started[1]["source_ids"]
    assert started[0]["source_ids"]["hand"] == (
        f"handshake:sim01/{session.name}:hand")
    assert started[1]["streams"]["markers"] == f"{prefix}-markers"
    runs = json.loads((session / "manifest.json").read_text())["lsl"]
    assert len(runs) == 2 and runs[0]["source_ids"] == runs[1]["source_ids"]
    assert os.environ["LSLAPICFG"]
