"""A dry run with --lsl, read by a real pylsl inlet in another process on the loopback
interface: the streams resolve by name, carry every CSV row (to float32) stamped with the
row's t, and the markers are the journal, one to one."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.lsl_ports import own_ports
from tests.lsl_support import lsl_environment, pylsl_or_skip, short_protocol

HERE = Path(__file__).resolve().parent


def _session(sessions: Path) -> Path:
    (found,) = sessions.glob("*/*-lslstep")
    return found


def _journal(session: Path) -> list[dict]:
    return [json.loads(x) for x in (session / "journal.jsonl").read_text().splitlines()]


def _rows(session: Path) -> pd.DataFrame:
    files = sorted(session.glob("[0-9][0-9]-*.csv"))
    return pd.concat([pd.read_csv(f) for f in files], ignore_index=True)


def _dry_run(tmp_path: Path, protocol: Path, env: dict, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "dry-run", str(protocol), "--sessions",
         str(tmp_path / "s"), "--quiet", "--lsl", "--lsl-wait", "30", *extra],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _inlet(prefix: str, out: Path, env: dict, *extra: str) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, str(HERE / "lsl_inlet.py"), prefix, str(out), *extra],
                         env=env, stdout=subprocess.PIPE, text=True)
    return p


def test_dry_run_streams_equal_the_csv_rows_and_the_journal(tmp_path: Path) -> None:
    pylsl_or_skip()
    env = lsl_environment(tmp_path)
    protocol, prefix = short_protocol(tmp_path)
    out = tmp_path / "inlet.json"
    run = _dry_run(tmp_path, protocol, env)
    inlet = _inlet(prefix, out, env)
    assert inlet.stdout.readline().strip() == "ready"
    assert inlet.wait(timeout=90) == 0
    _out, err = run.communicate(timeout=60)
    assert run.returncode == 0, err
    got = json.loads(out.read_text())
    session = _session(tmp_path / "s")
    rows = _rows(session)
    journal = _journal(session)
    started = next(e for e in journal if e["event"] == "lsl_started")
    offset = started["lsl_offset_s"]

    # stable source ids: the session's own
    sid = f"{session.parent.name}/{session.name}"
    assert got["info"]["hand"]["source_id"] == f"handshake:{sid}:hand"
    for label in ("FSR1", "FSR2", "FSR3", "F_h", "<unit>N</unit>", "sim01",
                  "<software_version>"):
        assert label in got["info"]["sensors"]["desc"]

    hand = got["data"]["hand"]
    sensors = got["data"]["sensors"]
    assert len(hand["samples"]) == len(rows)
    new_frames = rows["seq"].diff().ne(0)
    assert len(sensors["samples"]) == int(new_frames.sum()) == len(rows)
    h = np.array(hand["samples"])
    assert (h[:, 0] == rows["q_ref"]).all() and (h[:, 1] == rows["q_output"]).all()
    assert (h[:, 2] == rows["current_mA"]).all()
    s = np.array(sensors["samples"], dtype=np.float32)
    want = rows[["FSR1", "FSR2", "FSR3", "F_h"]].to_numpy().astype(np.float32)
    assert np.array_equal(s, want)
    assert rows["F_h"].max() > 1.0  # a real squeeze went through, not zeros

    for stream in (hand, sensors):
        ts = np.array(stream["stamps"])
        assert (np.diff(ts) > 0).all()
        lag = ts - rows["t"].to_numpy()
        assert np.max(np.abs(lag - np.median(lag))) < 1e-3
        assert abs(np.median(lag) - offset) < 1e-3
    # a sensor sample is stamped when the board took it: the row's t_sample_s (the clock fit)
    assert np.allclose(np.array(sensors["stamps"]) - rows["t_sample_s"].to_numpy(), offset,
                       atol=1e-6)

    after = journal[journal.index(started):]
    marked = [e for e in after if e["event"] not in ("lsl_closed", "external_marker")]
    markers = [json.loads(m[0]) for m in got["data"]["markers"]["samples"]]
    assert len(markers) == len(marked)
    for m, e in zip(markers, marked, strict=True):
        if e["event"] == "trial_ended":
            assert m.pop("controller") is None  # step trials run no controller
        assert m == e
    mts = np.array(got["data"]["markers"]["stamps"])
    assert np.allclose(mts, [e["t"] + offset for e in marked], atol=1e-6)
    assert (np.diff(mts) >= 0).all()
    assert {"trial_started", "trial_ended", "state", "run_ended"} <= {m["event"] for m in markers}


@pytest.mark.parametrize("how", ["stalled", "crashed"])
def test_a_stalled_or_crashed_consumer_does_not_stop_the_run(tmp_path: Path, how: str) -> None:
    pylsl_or_skip()
    env = lsl_environment(tmp_path)
    protocol, prefix = short_protocol(tmp_path)
    inlet = _inlet(prefix, tmp_path / "unused.json", env, "--stall")
    run = _dry_run(tmp_path, protocol, env, "--realtime")
    try:
        assert inlet.stdout.readline().strip() == "ready"
        if how == "stalled":
            inlet.send_signal(signal.SIGSTOP)
        else:
            inlet.kill()
        _out, err = run.communicate(timeout=60)
    finally:
        if inlet.poll() is None:
            inlet.send_signal(signal.SIGCONT)
            inlet.kill()
        inlet.wait()
    assert run.returncode == 0, err
    session = _session(tmp_path / "s")
    journal = _journal(session)
    closed = next(e for e in journal if e["event"] == "lsl_closed")
    assert closed["failures"] == [] and closed["dropped"] == 0
    assert closed["hand_samples"] == len(_rows(session))
    ended = next(e for e in journal if e["event"] == "run_ended")
    # the run completed with every row streamed; its lateness next to a run without LSL is
    # measured by bench/lsl.py (on a shared machine a single run's late ticks are noise)
    assert ended["status"] == "completed" and ended["hand_opened"]


def test_a_wait_that_ends_without_inlets_names_the_streams_left_without_one(
        tmp_path: Path) -> None:
    pylsl_or_skip()
    env = own_ports(lsl_environment(tmp_path))
    protocol, prefix = short_protocol(tmp_path)
    run = subprocess.run(
        [sys.executable, "-m", "orchestrator", "dry-run", str(protocol), "--sessions",
         str(tmp_path / "s"), "--quiet", "--lsl", "--lsl-wait", "0.5"],
        env=env, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert run.returncode == 0, run.stderr
    names = ", ".join(f"{prefix}-{k}" for k in ("sensors", "hand", "markers"))
    assert f"no inlet yet on {names}; going on (the streams stay open" in run.stderr
