"""One writer per study: a live ``study.lock`` refuses a second ``study next`` or
``study dry-run`` (exit 2, naming the PID, nothing written); a dead holder's lock is taken
over and the takeover is journaled; the lock is gone after a run."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys

import pytest

from orchestrator.cli import main as handshake
from tests.study_helpers import make_study, status, tree


def _lock(folder, pid: int) -> None:
    (folder / "study.lock").write_text(json.dumps(
        {"pid": pid, "host": socket.gethostname(), "command": "study next",
         "since_utc": "2026-01-01T00:00:00Z"}))


@pytest.fixture
def live_pid():
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    yield proc.pid
    proc.kill()
    proc.wait()


@pytest.mark.parametrize("command", [["next", "--dry-run"], ["dry-run", "-j", "2"]])
def test_a_second_run_on_a_busy_study_is_refused_naming_the_holder(tmp_path, capsys, live_pid,
                                                                    command):
    folder, _ = make_study(tmp_path)
    _lock(folder, live_pid)
    before = tree(folder)
    capsys.readouterr()
    assert handshake(["study", command[0], str(folder), *command[1:]]) == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err] and f"in use by PID {live_pid}" in err
    assert tree(folder) == before
    assert not list((folder / "sessions").iterdir())


def test_a_session_left_behind_while_the_lock_is_live_shows_as_running(tmp_path, capsys,
                                                                       live_pid):
    folder, _ = make_study(tmp_path)
    assert handshake(["study", "next", str(folder), "--dry-run"]) == 0
    manifest = next((folder / "sessions" / "P01").glob("*/manifest.json"))
    m = json.loads(manifest.read_text())
    manifest.write_text(json.dumps({**m, "status": "running"}))
    _lock(folder, live_pid)
    assert status(folder, capsys)["participants"][0]["status"] == "running"
    (folder / "study.lock").unlink()
    assert status(folder, capsys)["participants"][0]["status"] == "aborted"


def test_a_dead_holders_lock_is_taken_over_and_logged(tmp_path):
    folder, _ = make_study(tmp_path, 1)
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()  # a PID that certainly exited
    _lock(folder, proc.pid)
    assert handshake(["study", "next", str(folder), "--dry-run"]) == 0
    events = [json.loads(x) for x in (folder / "journal.jsonl").read_text().splitlines()]
    takeover = [e for e in events if e["event"] == "lock_taken_over"]
    assert len(takeover) == 1
    assert takeover[0]["stale_pid"] == proc.pid and takeover[0]["pid"] == os.getpid()
    assert [e["event"] for e in events].index("lock_taken_over") < [
        e["event"] for e in events].index("session_started")
    assert not (folder / "study.lock").exists()
