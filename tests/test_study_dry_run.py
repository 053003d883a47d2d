"""``study dry-run -j N``: every remaining participant in N worker processes, and each
participant's trial files byte-identical whatever N is (seeds come from the id, never from
the worker), in the participant's frozen order."""

from __future__ import annotations

import json
import os

from orchestrator.cli import main as handshake
from tests.study_helpers import make_study, status, trial_digests


def test_trial_files_are_byte_identical_for_j1_and_j2(tmp_path, capsys):
    one, _ = make_study(tmp_path, 4, name="one")
    two, _ = make_study(tmp_path, 4, name="two")
    assert handshake(["study", "dry-run", str(one), "-j", "1"]) == 0
    assert handshake(["study", "dry-run", str(two), "-j", "2"]) == 0
    a, b = trial_digests(one), trial_digests(two)
    assert sorted(a) == ["P01", "P02", "P03", "P04"]
    assert all(len(files) == 4 for files in a.values())
    assert a == b
    # and the data differ between participants: the seeds really come from the id
    assert len({files["01-calibrate_q0.csv"] for files in a.values()}) > 1
    st = status(two, capsys)
    assert [p["status"] for p in st["participants"]] == ["completed"] * 4
    for p in st["participants"]:
        manifest = json.loads((two / p["sessions"][0] / "manifest.json").read_text())
        ran = [t["controller"] for t in manifest["schedule"]["trials"]
               if t["kind"] == "user_study"]
        assert ran == p["controller_order"]
        assert manifest["study"]["order"] == p["controller_order"]
    events = [json.loads(x) for x in (two / "journal.jsonl").read_text().splitlines()]
    assert sorted(e["participant"] for e in events if e["event"] == "session_ended") == [
        "P01", "P02", "P03", "P04"]
    workers = {e["worker_pid"] for e in events if e["event"] == "session_started"}
    assert 1 <= len(workers) <= 2 and os.getpid() not in workers


def test_a_second_dry_run_of_a_finished_study_says_so(tmp_path, capsys):
    folder, _ = make_study(tmp_path, 1)
    assert handshake(["study", "dry-run", str(folder)]) == 0
    capsys.readouterr()
    assert handshake(["study", "dry-run", str(folder), "-j", "2"]) == 0
    assert "every participant is done" in capsys.readouterr().out


def test_ctrl_c_aborts_the_running_participants_safely_and_starts_nobody_new(tmp_path, capsys):
    """SIGINT to the process group (what Ctrl-C sends): the workers' runs take the emergency
    path, the parent starts nobody else, exits 130 and drops the lock."""
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    folder = tmp_path / "study"
    assert handshake(["study", "init", str(folder), "--protocol",
                      str(root / "protocols" / "user_study.yaml"), "--participants", "4"]) == 0
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "study", "dry-run",
                             str(folder), "-j", "2"], cwd=root, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list((folder / "sessions").glob("*/*/02-*.csv"))) == 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    st = status(folder, capsys)
    got = {p["id"]: (p["status"], p["note"]) for p in st["participants"]}
    assert got["P01"] == ("aborted", "interrupted (Ctrl-C)")
    assert got["P02"] == ("aborted", "interrupted (Ctrl-C)")
    assert got["P03"][0] == got["P04"][0] == "not started"
    assert not (folder / "study.lock").exists()
    for p in ("P01", "P02"):
        journal = next((folder / "sessions" / p).glob("*/journal.jsonl")).read_text()
        assert '"interrupted (Ctrl-C)"' in journal


def test_the_study_progress_bar_ends_at_every_trial_done(tmp_path):
    import io

    from rich.console import Console
    from rich.progress import MofNCompleteColumn, Progress

    from orchestrator.study.pool import dry_run_study, remaining
    from orchestrator.study.roster import load_study
    from orchestrator.study.state import participant_states

    folder, _ = make_study(tmp_path, 2)
    study = load_study(folder)
    screen = io.StringIO()
    console = Console(file=screen, force_terminal=True, width=120, color_system=None)
    with Progress(MofNCompleteColumn(), console=console) as progress:
        result = dry_run_study(study, remaining(participant_states(study)), 2,
                               progress=progress)
        task = progress.tasks[0]
    assert [r.status for r in result.ran] == ["completed", "completed"]
    assert (task.completed, task.total) == (8, 8)
    assert task.description == "study (2/2 participants)"
    assert screen.getvalue().split("\x1b[2K")[-1].startswith("8/8\n")  # the last frame drawn
