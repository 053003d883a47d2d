"""A whole study: P01 is stopped with ``x`` in its second trial and resumed, P02 withdraws,
P03 and P04 complete; then ``status`` and ``analyze`` say exactly that. A session folder
deleted by hand shows as missing data, never as completed."""

from __future__ import annotations

import json
import shutil

from orchestrator.cli import main as handshake
from orchestrator.simulation.operator import SimulatedOperator
from orchestrator.study.roster import load_study
from orchestrator.study.sessions import run_next_simulated
from orchestrator.study.state import next_participant, participant_states
from tests.study_helpers import journal, make_study, status


class EmergencyOperator(SimulatedOperator):
    """The simulated operator, pressing ``x`` one second into the second trial."""

    def on_tick(self, orch, rec) -> None:
        handler = orch.handler
        if (orch.sub_state == "running" and orch.plan is not None and orch.plan.index == 2
                and rec.inputs.t - handler.t_start >= 1.0):
            orch.inputs.emergency("operator pressed x", "operator")
            return
        super().on_tick(orch, rec)


def test_abort_resume_withdraw_complete_then_status_and_analyze(tmp_path, capsys):
    folder, _ = make_study(tmp_path, 4)
    study = load_study(folder)
    first = next_participant(participant_states(study))
    ran = run_next_simulated(study, first, agent_factory=EmergencyOperator)
    assert (first.id, ran.status, ran.exit_code, ran.trials_done) == ("P01", "aborted", 3, 1)

    st = status(folder, capsys)
    p01 = st["participants"][0]
    assert (p01["status"], p01["trials_done"], p01["trials_total"]) == ("aborted", 1, 4)
    assert "resume P01 at trial 2 of 4" in st["next"]

    # study next resumes P01's interrupted session (the same folder), not a new one
    assert handshake(["study", "next", str(folder), "--dry-run"]) == 0
    assert handshake(["study", "withdraw", str(folder), "P02", "--reason",
                      "felt unwell after the q0 calibration"]) == 0
    assert handshake(["study", "dry-run", str(folder), "-j", "2"]) == 0

    st = status(folder, capsys)
    rows = {p["id"]: p for p in st["participants"]}
    assert {k: v["status"] for k, v in rows.items()} == {
        "P01": "completed", "P02": "withdrawn", "P03": "completed", "P04": "completed"}
    assert len(rows["P01"]["sessions"]) == 1 and rows["P01"]["trials_done"] == 4
    assert rows["P02"]["sessions"] == [] and "felt unwell" in rows["P02"]["note"]
    p01_manifest = json.loads((folder / rows["P01"]["sessions"][0] / "manifest.json")
                              .read_text())
    assert p01_manifest["resumes"][0]["at_trial"] == 2
    assert "every participant is done" in st["next"]
    assert "withdrawn" in (folder / "study.yaml").read_text().split("id: P02")[1].split(
        "id: P03")[0]
    events = journal(folder)
    assert [e["participant"] for e in events if e["event"] == "withdrawn"] == ["P02"]
    assert [e["resumed"] for e in events
            if e["event"] == "session_started" and e["participant"] == "P01"] == [False, True]

    capsys.readouterr()
    out = tmp_path / "report"
    assert handshake(["study", "analyze", str(folder), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["participants_used"] == ["P01", "P03", "P04"]
    assert summary["excluded"] == [{"participant": "P02", "status": "withdrawn", "reason":
                                    "withdrawn: felt unwell after the q0 calibration"}]
    assert summary["handshakes"]["n_trials"] == 9  # 3 participants x 3 controllers
    descriptive = summary["questionnaire"]["descriptive"]
    assert {d["n"] for d in descriptive} == {3}
    assert {d["controller"] for d in descriptive} == {"C1", "C2", "C3"}
    assert [e["outcome"] for e in summary["order_effect"]] == ["Q1", "Q2", "Q3", "Q4", "Q5",
                                                                "F_h"]
    report = (out / "report.md").read_text()
    sections = ["## Participants", "## Questions (Table 6.1)", "## Handshake statistics (6.1.1)",
                "## How the controllers are rated (6.1.2)", "## Per participant",
                "## Order effect"]
    assert [report.index(s) for s in sections] == sorted(report.index(s) for s in sections)
    assert "| P02 | withdrawn | withdrawn: felt unwell after the q0 calibration |" in report
    assert "### P02" not in report and "### P01" in report
    assert (out / "figures" / "order_effect.png").stat().st_size > 10_000
    assert (out / "figures" / "questionnaire.png").is_file()


def test_a_deleted_session_folder_is_missing_data_never_completed(tmp_path, capsys):
    folder, _ = make_study(tmp_path, 2)
    assert handshake(["study", "dry-run", str(folder)]) == 0
    st = status(folder, capsys)
    session = folder / st["participants"][0]["sessions"][0]
    shutil.rmtree(session)
    st = status(folder, capsys)
    p01 = st["participants"][0]
    assert p01["status"] == "missing data" and session.name in p01["note"]
    assert st["participants"][1]["status"] == "completed"
    # a trial file deleted by hand is missing data too
    other = folder / st["participants"][1]["sessions"][0]
    next(other.glob("03-*.csv")).unlink()
    assert status(folder, capsys)["participants"][1]["status"] == "missing data"
    capsys.readouterr()
    assert handshake(["study", "analyze", str(folder), "--out", str(tmp_path / "a")]) == 2
    assert "no participant has completed" in capsys.readouterr().err


def test_a_session_run_by_hand_in_another_order_is_flagged(tmp_path, capsys):
    folder, protocol = make_study(tmp_path, 2)
    assert handshake(["dry-run", str(protocol), "--participant", "P02", "--sessions",
                      str(folder / "sessions"), "--quiet"]) == 0
    st = status(folder, capsys)
    p02 = st["participants"][1]
    ran = json.loads((folder / "sessions" / "P02").glob("*/manifest.json").__next__()
                     .read_text())["schedule"]["trials"]
    ran = [t["controller"] for t in ran if t["kind"] == "user_study"]
    assert ran != p02["controller_order"]  # the protocol's own shuffle, not the design's row
    assert p02["status"] == "completed" and "not the frozen order" in p02["note"]


def test_when_everyone_is_withdrawn_status_does_not_send_the_operator_to_analyze(tmp_path,
                                                                                 capsys):
    folder, _ = make_study(tmp_path, 2)
    for pid in ("P01", "P02"):
        assert handshake(["study", "withdraw", str(folder), pid, "--reason", "test"]) == 0
    st = status(folder, capsys)
    assert "study analyze" not in st["next"]
    assert st["next"].startswith("every participant is withdrawn: there is nothing to analyse")
    capsys.readouterr()
    assert handshake(["study", "analyze", str(folder), "--out", str(tmp_path / "a")]) == 2
    assert "no participant has completed" in capsys.readouterr().err
