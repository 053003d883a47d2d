"""``handshake schedule PROTOCOL --participant ID`` prints, before any session, exactly the
order a run of that participant then gets; ``--study`` prints the study's frozen order."""

from __future__ import annotations

import json

from orchestrator.cli import main as handshake
from tests.study_helpers import MINI, make_study, status


def _manifest_order(session) -> list[str]:
    m = json.loads((session / "manifest.json").read_text())
    return [t["controller"] for t in m["schedule"]["trials"] if t["kind"] == "user_study"]


def test_schedule_prints_the_order_the_dry_run_then_uses(tmp_path, capsys):
    protocol = tmp_path / "mini_study.yaml"
    protocol.write_text(MINI)
    capsys.readouterr()
    assert handshake(["schedule", str(protocol), "--participant", "Q07", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert list((tmp_path).iterdir()) == [protocol]  # nothing written
    assert handshake(["dry-run", str(protocol), "--participant", "Q07", "--sessions",
                      str(tmp_path / "s"), "--quiet"]) == 0
    session = next((tmp_path / "s" / "Q07").glob("*/manifest.json")).parent
    manifest = json.loads((session / "manifest.json").read_text())
    assert printed == manifest["schedule"]
    capsys.readouterr()
    assert handshake(["schedule", str(protocol), "--participant", "Q07"]) == 0
    assert ("controller order: " + " ".join(_manifest_order(session))) in capsys.readouterr().out


def test_schedule_of_a_study_participant_is_the_frozen_order(tmp_path, capsys):
    folder, _ = make_study(tmp_path, 3)
    order = status(folder, capsys)["participants"][2]["controller_order"]
    assert handshake(["schedule", "--study", str(folder), "--participant", "P03", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert [t["controller"] for t in printed["trials"] if t["kind"] == "user_study"] == order
    assert handshake(["study", "next", str(folder), "--dry-run", "--participant", "P03"]) == 0
    session = next((folder / "sessions" / "P03").glob("*/manifest.json")).parent
    assert _manifest_order(session) == order


def test_schedule_refuses_bad_ids(tmp_path, capsys):
    protocol = tmp_path / "mini_study.yaml"
    protocol.write_text(MINI)
    assert handshake(["schedule", str(protocol), "--participant", "Jane Doe"]) == 2
    assert "refused" in capsys.readouterr().err
    folder, _ = make_study(tmp_path, 2)
    assert handshake(["schedule", "--study", str(folder), "--participant", "P09"]) == 2
    assert "no participant 'P09'" in capsys.readouterr().err
