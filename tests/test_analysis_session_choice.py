"""analyze uses only completed sessions of one protocol unless told otherwise, says which it
used and why it skipped the others, and refuses an unknown controller in --compare."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from orchestrator.cli import main
from orchestrator.simulation.synthetic import likert_answers, write_session

SHA_A, SHA_B = "a" * 64, "b" * 64


def _edit(folder: Path, **changes) -> None:
    path = folder / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest.update(changes)
    path.write_text(json.dumps(manifest))


@pytest.fixture()
def lab(tmp_path) -> Path:
    """P1-P3 completed under protocol A (P3 without C5), P4 aborted under A with q0 = 0,
    P5 completed under an edited protocol B of the same name."""
    root = tmp_path / "sessions"
    for i, p in enumerate(["P1", "P2", "P3", "P4", "P5"]):
        controllers = ("C1", "C2", "C3", "C5") if p != "P3" else ("C1", "C2", "C3")
        t = write_session(root, p, 9000.0 + i, seed=i, controllers=controllers,
                          repetitions=1, handshakes=(3, 5))
        _edit(t.path, protocol_sha256=SHA_B if p == "P5" else SHA_A)
        if p == "P4":
            _edit(t.path, status="aborted", q0=0)
    return root


def _run(capsys, *args: str) -> tuple[int, str, str]:
    code = main(["analyze", *args, "--no-figures"])
    c = capsys.readouterr()
    return code, c.out, c.err


def test_sessions_of_two_protocols_are_refused_naming_both(lab, tmp_path, capsys):
    code, _, err = _run(capsys, str(lab), "--out", str(tmp_path / "o"))
    assert code == 2
    assert "sessions of 2 versions of protocol 'study' in one call" in err
    assert "study (sha aaaaaaaa): 3 session(s)" in err and "study (sha bbbbbbbb): 1" in err
    assert "--allow-mixed-protocols" in err and err.count("\n") == 1


def test_by_default_only_completed_sessions_of_one_protocol_are_used(lab, tmp_path, capsys):
    (lab / "P5").rename(tmp_path / "P5-elsewhere")
    code, out, _ = _run(capsys, str(lab), "--json", "--out", str(tmp_path / "o"))
    assert code == 0
    s = json.loads(out)
    assert [r["participant"] for r in s["sessions"]] == ["P1", "P2", "P3"]
    assert all(r["status"] == "completed" for r in s["sessions"])
    assert [r["trials"] for r in s["sessions"]] == [4, 4, 3]
    ((skipped),) = s["skipped_sessions"]
    assert skipped["participant"] == "P4"
    assert skipped["reason"] == "status 'aborted', not completed (--include-aborted takes it)"
    assert set(s["handshakes"]["by_participant"]) == {"P1", "P2", "P3"}
    assert s["handshakes"]["by_controller"]["C5"]["n_participants"] == 2
    assert s["handshakes"]["by_controller"]["C1"]["n_participants"] == 3
    report = (tmp_path / "o" / "report.md").read_text()
    used = report.index("### Sessions used")
    assert used < report.index("## Handshakes")  # the report opens with what it used
    assert "| participant | protocol | status | trials | q0 | session |" in report
    assert "| P1 | study (sha aaaaaaaa) | completed | 4 | 9000 |" in report
    assert "| P4 |" in report.split("### Sessions skipped")[1].split("##")[0]
    assert "| C5 | " in report and "| n_participants |" in report


def test_include_aborted_and_allow_mixed_widen_the_choice_and_say_so(lab, tmp_path, capsys):
    code, out, _ = _run(capsys, str(lab), "--json", "--include-aborted",
                        "--allow-mixed-protocols", "--out", str(tmp_path / "o"))
    assert code == 0
    s = json.loads(out)
    assert [r["participant"] for r in s["sessions"]] == ["P1", "P2", "P3", "P4", "P5"]
    assert {r["status"] for r in s["sessions"]} == {"completed", "aborted"}
    assert s["skipped_sessions"] == []
    report = (tmp_path / "o" / "report.md").read_text()
    assert "--include-aborted: sessions that did not complete are included." in report
    assert "--allow-mixed-protocols: sessions of different protocols are pooled." in report
    assert "| P4 | study (sha aaaaaaaa) | aborted | 4 | 0 |" in report


def test_protocol_picks_one_protocol_by_name(tmp_path, capsys):
    root = tmp_path / "sessions"
    a = write_session(root, "P1", 9000.0, controllers=("C1", "C2"), repetitions=1)
    b = write_session(root, "P2", 9000.0, controllers=("C1", "C2"), repetitions=1)
    _edit(b.path, protocol_name="pilot")
    code, out, _ = _run(capsys, str(root), "--json", "--protocol", "study", "--out",
                        str(tmp_path / "o"))
    assert code == 0
    s = json.loads(out)
    assert [r["session"] for r in s["sessions"]] == [str(a.path)]
    assert s["skipped_sessions"][0]["reason"] == "protocol 'pilot', not --protocol 'study'"


def test_a_trial_file_of_an_aborted_session_given_alone_is_skipped(lab, tmp_path, capsys):
    (p4,) = (lab / "P4").iterdir()
    files = [str(f) for f in sorted(p4.glob("*-user_study-*.csv"))]
    code, _, err = _run(capsys, *files, "--json", "--out", str(tmp_path / "o"))
    assert code == 2
    assert f"every session was skipped ({p4}: status 'aborted', not completed" in err
    code, out, _ = _run(capsys, *files, "--json", "--include-aborted", "--out",
                        str(tmp_path / "o"))
    assert code == 0 and json.loads(out)["sessions"][0]["status"] == "aborted"


def test_compare_with_an_unknown_controller_is_refused(lab, tmp_path, capsys):
    (lab / "P5").rename(tmp_path / "P5-elsewhere")
    code, out, err = _run(capsys, str(lab), "--compare", "C2,C9", "--out",
                          str(tmp_path / "o"))
    assert code == 2
    assert err == ("handshake analyze: --compare C2,C9: no controller 'C9' in the data "
                   "(controllers: C1, C2, C3, C5)\n")
    assert not (tmp_path / "o" / "report.md").exists()


def _questionnaire_sessions(root: Path, scales: dict[str, int | None]) -> dict[str, Path]:
    """One session per participant, answers in responses.csv, a protocol copy asking on the
    given scale (None: the user_study kind's default), each its own protocol hash."""
    out = {}
    for i, (p, scale) in enumerate(scales.items()):
        t = write_session(root, p, 9000.0, seed=i, controllers=("C1", "C2"), repetitions=1,
                          responses=likert_answers(np.random.default_rng(i), ("C1", "C2"), 1,
                                                   {}))
        _edit(t.path, protocol_sha256=str(i) * 64)
        own = f"\n    scale: {scale}" if scale is not None else ""
        (t.path / "protocol.yaml").write_text(f"name: study\nphases:\n  - kind: user_study{own}\n")
        out[p] = t.path
    return out


@pytest.mark.parametrize("seven", [7, None], ids=["stated", "the kind's default"])
def test_answers_on_two_likert_scales_are_refused_not_pooled(tmp_path, capsys, seven):
    root = tmp_path / "sessions"
    s = _questionnaire_sessions(root, {"P1": 5, "P2": seven})
    code, _, err = _run(capsys, str(root), "--allow-mixed-protocols", "--out",
                        str(tmp_path / "o"))
    assert code == 2
    assert err == (f"handshake analyze: {s['P1'] / 'protocol.yaml'}: phase 'user_study' asks "
                   f"on a 1-5 scale here but on a 1-7 scale in {s['P2']}; means on different "
                   "scales cannot be pooled: pick one version of the protocol (--protocol-sha)\n")
    assert not (tmp_path / "o" / "report.md").exists()


def test_sessions_of_one_likert_scale_report_that_scale(tmp_path, capsys):
    root = tmp_path / "sessions"
    _questionnaire_sessions(root, {"P1": 5, "P2": 5})
    code, out, _ = _run(capsys, str(root), "--allow-mixed-protocols", "--json", "--out",
                        str(tmp_path / "o"))
    assert code == 0
    assert json.loads(out)["questionnaire"]["scale"] == 5
    assert "Answers on a 1-5 scale" in (tmp_path / "o" / "report.md").read_text()
