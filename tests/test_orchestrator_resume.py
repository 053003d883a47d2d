"""Crash and resume: a realtime dry run killed with SIGKILL mid-trial loses at most the last
100 ms of samples, every file still parses, and ``handshake resume`` finishes the study with the
same frozen schedule (completed trials kept, the interrupted one redone)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from datetime import datetime
from pathlib import Path

import pytest

from orchestrator.cli import main as handshake
from tests.conftest import sigkill_once_written
from tests.study_helpers import MINI

# the study tests' small study, with C4 (the delayed controller) in place of C3
STUDY = MINI.replace("[C1, C2, C3]", "[C1, C2, C4]")
assert STUDY != MINI


def _journal(session: Path) -> list[dict]:
    return [json.loads(line) for line in (session / "journal.jsonl").read_text().splitlines()]


def _csv_rows(path: Path) -> list[list[str]]:
    """Rows of a trial CSV; a torn last line (no newline) is the only damage allowed."""
    text = path.read_text()
    lines = text.split("\n")
    torn = lines[-1] != ""
    body = lines[:-1]
    rows = list(csv.reader(body))
    width = len(rows[0])
    assert all(len(r) == width for r in rows), f"{path.name}: a row in the middle is damaged"
    if torn:
        assert len(lines[-1].split(",")) <= width
    return rows[1:]


def _utc(s: str) -> float:
    return datetime.fromisoformat(s.replace("Z", "+00:00")).timestamp()


@pytest.mark.stall_guard  # a 100 ms wall-clock budget: rerun only after a host stall
def test_sigkill_mid_trial_loses_at_most_100_ms_and_resume_completes_the_same_schedule(
    tmp_path: Path,
) -> None:
    protocol = tmp_path / "mini_study.yaml"
    protocol.write_text(STUDY)
    sessions = tmp_path / "sessions"
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "dry-run", str(protocol), "--realtime",
         "--participant", "K01", "--sessions", str(sessions), "--quiet"],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    target, killed_at = sigkill_once_written(  # well into the second study trial
        proc, sessions, "K01/*/03-user_study-*.csv", "its third trial")
    session = target.parent
    schedule_before = json.loads((session / "manifest.json").read_text())["schedule"]

    # every file parses; the journal has whole lines only
    journal = _journal(session)
    for path in sorted(session.glob("*.csv")):
        if not path.name.startswith("responses"):
            _csv_rows(path)
    # no more than the last 100 ms of samples are missing: map run time to wall time via the
    # journal (t and utc written together), then compare the last row with the kill
    offset = _utc(journal[-1]["utc"]) - journal[-1]["t"]
    last_t = float(_csv_rows(target)[-1][5])
    missing = killed_at - (last_t + offset)
    assert missing <= 0.1 + 0.02, f"{missing * 1000:.0f} ms of samples lost"

    # resume on the simulated rig finishes the study with the same schedule
    code = handshake(["resume", str(session), "--dry-run", "--quiet"])
    assert code == 0
    manifest = json.loads((session / "manifest.json").read_text())
    assert manifest["status"] == "completed"
    assert manifest["schedule"] == schedule_before
    assert manifest["resumes"] and manifest["resumes"][0]["at_trial"] == 3
    assert (session / "03-user_study-" f"{target.stem.rsplit('-', 1)[1]}-interrupted-1.csv"
            ).is_file()
    with (session / "responses-user_study.csv").open() as f:
        responses = list(csv.DictReader(f))
    planned = [t["controller"] for t in schedule_before["trials"] if t["kind"] == "user_study"]
    assert [r["controller"] for r in responses] == planned
    assert [int(r["trial"]) for r in responses] == [2, 3, 4]
    assert any(e["event"] == "resumed" for e in _journal(session))


def test_resume_of_a_completed_session_says_there_is_nothing_to_do(tmp_path: Path,
                                                                    capsys) -> None:
    protocol = tmp_path / "mini_study.yaml"
    protocol.write_text(STUDY)
    assert handshake(["dry-run", str(protocol), "--participant", "K02",
                      "--sessions", str(tmp_path), "--quiet"]) == 0
    session = Path(capsys.readouterr().out.strip().splitlines()[-1])
    assert handshake(["resume", str(session), "--dry-run"]) == 0
    assert "nothing to resume" in capsys.readouterr().err


def test_resume_refuses_a_folder_that_is_not_a_session(tmp_path: Path, capsys) -> None:
    assert handshake(["resume", str(tmp_path)]) == 2
    assert "not a session folder" in capsys.readouterr().err
