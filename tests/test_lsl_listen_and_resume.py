"""--lsl-listen writes another LSL stream's markers into journal.jsonl with both clocks; the
streams' source ids stay the same when an interrupted session is resumed (LabRecorder
reconnects)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import uuid
from pathlib import Path

import pytest

from orchestrator.cli import main
from orchestrator.control.clock import VirtualClock
from orchestrator.lab.options import LabOptions, lab_streams
from orchestrator.run.launch import prepare_new
from orchestrator.simulation.operator import SimulatedOperator
from orchestrator.simulation.rig import SimRunOptions, build_sim_rig, run_prepared
from tests.lsl_ports import own_ports
from tests.lsl_support import lsl_environment, pylsl_or_skip, short_protocol

SENDER = """
import json, sys, time, pylsl
name, seconds = sys.argv[1], float(sys.argv[2])
out = pylsl.StreamOutlet(pylsl.StreamInfo(name, "Markers", 1, 0, "string", name + "-id"))
print("up", flush=True)
sent, end, k = [], time.monotonic() + seconds, 0
while time.monotonic() < end:  # from the start: the listener must be connected in time
    ts = pylsl.local_clock()
    out.push_sample([f"trigger-{k}"], ts)
    sent.append([f"trigger-{k}", ts])
    k += 1
    time.sleep(0.05)
print(json.dumps(sent), flush=True)
"""


def _journal(session: Path) -> list[dict]:
    return [json.loads(x) for x in (session / "journal.jsonl").read_text().splitlines()]


def _sender(env: dict, name: str, seconds: float) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", SENDER, name, str(seconds)], env=env,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "up"
    return proc


def test_listened_markers_from_half_a_second_on_reach_the_journal_and_breaks_are_told(
        tmp_path: Path) -> None:
    pylsl_or_skip()
    env = own_ports(lsl_environment(tmp_path), log_level=0)  # liblsl tells of the break
    protocol, _ = short_protocol(tmp_path)
    tag = uuid.uuid4().hex[:8]
    steady, breaker, missing = f"mocap{tag}", f"breaks{tag}", f"mocpa{tag}"
    senders = {steady: _sender(env, steady, 60.0), breaker: _sender(env, breaker, 7.0)}
    run = subprocess.run(
        [sys.executable, "-m", "orchestrator", "dry-run", str(protocol), "--realtime",
         "--sessions", str(tmp_path / "s"), "--quiet", "--lsl-wait", "2",
         "--lsl-listen", steady, "--lsl-listen", breaker, "--lsl-listen", missing],
        env=env, capture_output=True, text=True, timeout=90, stdin=subprocess.DEVNULL)
    senders[steady].kill()
    sent = json.loads(senders[breaker].communicate(timeout=30)[0])
    assert run.returncode == 0, run.stderr
    # --quiet without a terminal: the session path only, no status line each second
    assert len(run.stdout.strip().splitlines()) == 1, run.stdout
    (session,) = (tmp_path / "s").glob("*/*")
    journal = _journal(session)
    base = next(e for e in journal if e["event"] == "lsl_listening")
    began = base["t"] + base["lsl_offset_s"]  # the listeners' start on the LSL clock
    got = [e for e in journal if e["event"] == "external_marker" and e["stream"] == breaker]
    expected = [m for m in sent if m[1] >= began + 0.5]
    assert len(expected) >= 20
    assert [[e["marker"], e["lsl_time"]] for e in got if e["lsl_time"] >= began + 0.5] == \
        expected  # every one, in order, with the sender's stamp
    for e in got:
        assert e["source_id"] == f"{breaker}-id"
        assert abs(e["lsl_time_local"] - e["lsl_time"]) < 1e-3  # one host: no real offset
        assert e["session_t"] == pytest.approx(e["lsl_time_local"] - base["lsl_offset_s"])
    first = next(e["t"] for e in journal if e["event"] == "trial_started")
    live = [e["t"] - e["session_t"] for e in got if e["session_t"] > first]
    assert len(live) >= 5 and 0 <= min(live) and max(live) < 0.05  # journaled within ticks
    lost = [e for e in journal if e["event"] == "lsl_stream_lost"]
    assert [e["stream"] for e in lost] == [breaker]
    assert lost[0]["t"] > got[-1]["t"]
    (not_found,) = [e for e in journal if e["event"] == "lsl_listen_not_found"]
    assert not_found["stream"] == missing and not_found["waited_s"] == 2.0
    assert any(e["event"] == "external_marker" and e["stream"] == steady for e in journal)
    # liblsl's own lines went to the session's log, not to the terminal
    assert "Stream transmission broke off" in (session / "lsl.log").read_text()
    assert "broke off" not in run.stderr and "INFO|" not in run.stderr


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
    args = SimRunOptions(quiet=True, sessions=tmp_path / "s")
    lab_options = LabOptions(lsl=True, wait_s=0.0)
    prepared = prepare_new(protocol, "sim01", tmp_path / "s", clock, mode="dry-run")
    with lab_streams(lab_options, prepared, clock, "dry-run") as lab:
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


def test_a_listened_name_not_found_is_warned_on_the_panel(tmp_path: Path) -> None:
    pylsl_or_skip()
    env = own_ports(lsl_environment(tmp_path))
    protocol, _ = short_protocol(tmp_path)
    missing = f"EMG-trigers{uuid.uuid4().hex[:6]}"
    run = subprocess.run(  # no terminal: the panel prints its plain lines
        [sys.executable, "-m", "orchestrator", "dry-run", str(protocol), "--realtime",
         "--sessions", str(tmp_path / "s"), "--lsl-wait", "0.5", "--lsl-listen", missing],
        env=env, capture_output=True, text=True, timeout=90, stdin=subprocess.DEVNULL)
    assert run.returncode == 0, run.stderr
    assert f"no stream called '{missing}' found; check the name" in run.stdout
    (session,) = (tmp_path / "s").glob("*/*")
    (told,) = [e for e in _journal(session) if e["event"] == "lsl_listen_not_found"]
    assert told["stream"] == missing and told["waited_s"] == 0.5


LIBLSL_LIKE = """
import os, sys
from pathlib import Path
from orchestrator.lab.lsl_log import liblsl_stderr_to
with liblsl_stderr_to(Path(sys.argv[1])):
    os.write(2, b"[liblsl] stream went away\\n")  # as liblsl writes: the descriptor itself
    print("our own one-line message", file=sys.stderr)
os.write(2, b"after the run\\n")
"""


def test_liblsl_stderr_goes_to_the_session_log_and_ours_to_the_terminal(tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-c", LIBLSL_LIKE, str(tmp_path)],
                          env=lsl_environment(tmp_path), capture_output=True, text=True,
                          timeout=30)
    assert done.returncode == 0, done.stderr
    assert done.stderr == "our own one-line message\nafter the run\n"
    assert (tmp_path / "lsl.log").read_text() == "[liblsl] stream went away\n"


COMES_BACK = """
import json, sys, time, pylsl
from orchestrator.lab.lsl_listen import MarkerListener
name = sys.argv[1]
events, got = [], []
listener = MarkerListener(pylsl, name, got.append, lambda t: t,
                          lambda event, details, panel: events.append([event, panel]),
                          not_found_after_s=10)
def outlet():  # a new outlet is a new stream (uid) with the same name and source id
    return pylsl.StreamOutlet(pylsl.StreamInfo(name, "Markers", 1, 0, "string", name + "-id"))
def wait(what, seconds=10):
    end = time.monotonic() + seconds
    while not what():
        assert time.monotonic() < end, (events, [m["marker"] for m in got])
        time.sleep(0.01)
out = outlet()
listener.start()
wait(listener.connected.is_set)
out.push_sample(["before"])
wait(lambda: len(got) == 1)
del out  # the source's program ends: the inlet breaks
wait(lambda: events)
out = outlet()  # started again while the resolver still lists the one that went away
wait(lambda: len(events) > 1 and listener.connected.is_set())
out.push_sample(["after"])
wait(lambda: len(got) == 2)
listener.stop()
print(json.dumps({"events": events, "markers": [m["marker"] for m in got]}))
"""


def test_a_listened_stream_that_breaks_and_comes_back_is_journaled_back_not_failed(
        tmp_path: Path) -> None:
    pylsl_or_skip()
    env = own_ports(lsl_environment(tmp_path))
    name = f"restarts{uuid.uuid4().hex[:8]}"
    done = subprocess.run([sys.executable, "-c", COMES_BACK, name], env=env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    told = json.loads(done.stdout)
    assert [e for e, _panel in told["events"]] == ["lsl_stream_lost", "lsl_stream_back"]
    assert told["events"][1][1] == f"LSL {name}: back (was lost)"
    assert told["markers"] == ["before", "after"]
