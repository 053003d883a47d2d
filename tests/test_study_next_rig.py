"""``study next`` on the rig path when the session never begins: a port that does not open
leaves the participant "not started" (the run removes its empty folder, which is not lost
data), and the next ``study next`` takes the same participant again. A refused checklist at
the terminal: tests/test_terminal_study.py."""

from __future__ import annotations

import json
import shutil

from orchestrator.cli import main as handshake
from tests.study_helpers import journal, make_study, status

# this shared, loaded VM fails the doctor's timer check, which is not under test here
DOCTOR = ["--force"]


def test_a_port_that_does_not_open_leaves_the_participant_not_started(tmp_path, capsys):
    folder, _ = make_study(tmp_path, 2)
    code = handshake(["study", "next", str(folder), "--hand", str(tmp_path / "no-hand"),
                      "--sensors", str(tmp_path / "no-board"), *DOCTOR])
    assert code == 1
    assert "not started: SoftHand on" in capsys.readouterr().err
    assert not list((folder / "sessions").glob("*/*"))  # the run kept no empty folder
    st = status(folder, capsys)
    assert [(p["id"], p["status"], p["note"]) for p in st["participants"]] == [
        ("P01", "not started", ""), ("P02", "not started", "")]
    assert st["next"].startswith("next: run P01:")
    ended = [e for e in journal(folder) if e["event"] == "session_ended"]
    assert [(e["participant"], e["status"], e["folder_kept"]) for e in ended] == [
        ("P01", "not started", False)]
    # the next `study next` runs P01, not P02
    capsys.readouterr()
    assert handshake(["study", "next", str(folder), "--dry-run"]) == 0
    assert "/P01/" in capsys.readouterr().out
    assert status(folder, capsys)["participants"][0]["status"] == "completed"


def test_a_resume_that_cannot_open_its_ports_keeps_the_session_to_resume(tmp_path, capsys):
    folder, _ = make_study(tmp_path, 1)
    assert handshake(["study", "dry-run", str(folder)]) == 0
    session = folder / status(folder, capsys)["participants"][0]["sessions"][0]
    manifest = json.loads((session / "manifest.json").read_text())
    manifest.update(status="aborted", completed_trials=manifest["completed_trials"][:2])
    (session / "manifest.json").write_text(json.dumps(manifest))
    assert handshake(["study", "next", str(folder), "--hand", str(tmp_path / "no-hand"),
                      "--sensors", str(tmp_path / "no-board"), *DOCTOR]) == 1
    assert session.is_dir()  # recorded trials: never removed
    assert journal(folder)[-1]["folder_kept"] is True
    # deleting that folder by hand now is lost data, not a session that never began
    shutil.rmtree(session)
    p01 = status(folder, capsys)["participants"][0]
    assert p01["status"] == "missing data" and session.name in p01["note"]

