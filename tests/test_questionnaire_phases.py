"""Each questionnaire phase keeps its answers in its own responses-<phase>.csv and is analysed
on its own: its questions, its scale, its controllers. A session written before that (one
responses.csv holding every phase's rows under the first phase's header) is read row by row
with each trial's own phase, as it was written."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import yaml

from orchestrator.analysis import readers, report, stats
from orchestrator.analysis.dataset import load
from orchestrator.cli import main as handshake

ROOT = Path(__file__).resolve().parents[1]


def _protocol(tmp: Path, second_ids: list[str], second_scale: int, name: str) -> Path:
    """The shipped user study cut to 3 short trials a phase, then a second user-study phase
    asking ``second_ids`` on a 1-``second_scale`` scale."""
    doc = yaml.safe_load((ROOT / "protocols" / "user_study.yaml").read_text())
    doc["name"] = name
    first = doc["phases"][1]
    first.update(name="first", controllers=["C1", "C2", "C3"], repetitions=1, max_trial_s=4,
                 max_handshakes=2)
    second = {**first, "name": "second", "scale": second_scale,
              "questions": [{"id": i, "text": f"How {i}?", "low": "not", "high": "very"}
                            for i in second_ids]}
    doc["phases"].append(second)
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _dry_run(protocol: Path, sessions: Path, participants=("P01", "P02")) -> list[Path]:
    out = []
    for p in participants:
        assert handshake(["dry-run", str(protocol), "--participant", p, "--seed", "3",
                          "--sessions", str(sessions), "--quiet"]) == 0
        (folder,) = (sessions / p).glob("*-*")
        out.append(folder)
    return out


def _rows(path: Path) -> list[list[str]]:
    return list(csv.reader(path.open()))


def _analyze(capsys, sessions: Path, out: Path) -> dict:
    capsys.readouterr()
    code = handshake(["analyze", str(sessions), "--out", str(out), "--no-figures", "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def test_two_phases_with_different_questions_each_write_their_own_file(tmp_path, capsys):
    protocol = _protocol(tmp_path, ["comfort", "trust"], 5, "two_q")
    (folder, _) = _dry_run(protocol, tmp_path / "s")
    first, second = _rows(folder / "responses-first.csv"), _rows(folder / "responses-second.csv")
    assert first[0] == ["participant", "trial", "controller", "Q1", "Q2", "Q3", "Q4", "Q5",
                        "time_utc"]
    assert second[0] == ["participant", "trial", "controller", "comfort", "trust", "time_utc"]
    assert all(len(r) == 9 for r in first) and all(len(r) == 6 for r in second)
    assert [r[1] for r in first[1:]] == ["2", "3", "4"]
    assert [r[1] for r in second[1:]] == ["5", "6", "7"]
    assert not (folder / "responses.csv").exists()

    s = _analyze(capsys, tmp_path / "s", tmp_path / "out")
    phases = {p["phase"]: p for p in s["questionnaire"]["phases"]}
    assert phases["first"]["questions"] == ["Q1", "Q2", "Q3", "Q4", "Q5"]
    assert phases["second"]["questions"] == ["comfort", "trust"]
    assert (phases["first"]["scale"], phases["second"]["scale"]) == (7, 5)
    second_rows = [d for d in s["questionnaire"]["descriptive"] if d["phase"] == "second"]
    assert {d["question"] for d in second_rows} == {"comfort", "trust"}
    assert {d["controller"] for d in second_rows} == {"C1", "C2", "C3"}


def test_with_as_many_questions_the_second_phase_keeps_its_own_ids(tmp_path, capsys):
    ids = ["S1", "S2", "S3", "S4", "S5"]
    protocol = _protocol(tmp_path, ids, 7, "same_count")
    (folder, _) = _dry_run(protocol, tmp_path / "s")
    assert _rows(folder / "responses-second.csv")[0][3:8] == ids
    data = load([tmp_path / "s"])
    by_phase = {r.phase: set(r.answers) for r in data.responses}
    assert by_phase == {"first": {"Q1", "Q2", "Q3", "Q4", "Q5"}, "second": set(ids)}
    journal = [json.loads(x) for x in (folder / "journal.jsonl").read_text().splitlines()]
    answered = {e["trial"]: {k: e[k] for k in ids} for e in journal
                if e["event"] == "questionnaire_answered" and "S1" in e}
    read = {r.trial: r.answers for r in data.responses if r.participant == "P01"
            and r.phase == "second"}
    assert read == {t: {k: float(v) for k, v in a.items()} for t, a in answered.items()}


def _as_legacy(folder: Path) -> None:
    """Rewrite a session's answers as the old writer did: one responses.csv, the first
    phase's header, every phase's rows under it in trial order."""
    files = sorted(folder.glob("responses-*.csv"))
    rows = [r for f in files for r in _rows(f)[1:]]
    header = _rows(folder / "responses-first.csv")[0]
    rows.sort(key=lambda r: int(r[1]))
    with (folder / "responses.csv").open("w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows([header, *rows])
    for f in files:
        f.unlink()


@pytest.mark.parametrize("ids", [["comfort", "trust"], ["S1", "S2", "S3", "S4", "S5"]],
                         ids=["fewer fields than the header", "as many fields"])
def test_a_legacy_responses_csv_is_read_with_each_rows_own_phase(tmp_path, capsys, ids):
    protocol = _protocol(tmp_path, ids, 5, "legacy_two")
    _dry_run(protocol, tmp_path / "s")
    new = _analyze(capsys, tmp_path / "s", tmp_path / "new")["questionnaire"]
    for folder in (tmp_path / "s").glob("P*/*-*"):
        _as_legacy(folder)
    old = _analyze(capsys, tmp_path / "s", tmp_path / "old")["questionnaire"]
    assert old["descriptive"] == new["descriptive"] and old["tests"] == new["tests"]
    assert [p["scale"] for p in old["phases"]] == [7, 5]


def test_a_legacy_responses_csv_without_a_session_is_read_by_its_header(tmp_path):
    path = tmp_path / "responses.csv"
    path.write_text("participant,trial,controller,Q1,Q2,time_utc\nP1,2,C1,3,4,x\n")
    (r,) = readers.read_responses(path)
    assert (r.phase, r.trial, r.controller, r.answers) == ("", 2, "C1", {"Q1": 3.0, "Q2": 4.0})


def test_two_scales_in_one_protocol_are_analysed_per_phase(tmp_path, capsys):
    protocol = _protocol(tmp_path, ["Q1", "Q2", "Q3", "Q4", "Q5"], 5, "two_scales")
    _dry_run(protocol, tmp_path / "s")
    s = _analyze(capsys, tmp_path / "s", tmp_path / "out")
    assert [(p["phase"], p["scale"]) for p in s["questionnaire"]["phases"]] == [
        ("first", 7), ("second", 5)]
    text = (tmp_path / "out" / "report.md").read_text()
    assert "### Phase first\n\nAnswers on a 1-7 scale" in text
    assert "### Phase second\n\nAnswers on a 1-5 scale" in text
    # the same ids, two phases: each phase's means stay apart
    assert len([d for d in s["questionnaire"]["descriptive"] if d["question"] == "Q1"]) == 6
    header = _rows(tmp_path / "out" / "tables" / "questionnaire_descriptive.csv")[0]
    assert header[0] == "phase"


def _response(p: str, trial: int, c: str, v: float, phase: str = "") -> readers.Response:
    return readers.Response(p, trial, c, {"Q1": v, "Q2": 8 - v}, phase)


def test_answers_of_a_phase_without_controllers_are_analysed_by_phase_not_as_controller():
    answers = [_response(p, t, c, (i + t) % 7 + 1, "rating")
               for i, p in enumerate(["P1", "P2", "P3"]) for t, c in ((1, "C1"), (2, "C2"))]
    answers += [_response(p, 9, "", i + 2, "closing") for i, p in enumerate(["P1", "P2", "P3"])]
    groups = stats.questionnaire_phases(answers)
    assert list(groups) == ["rating", "closing"]
    closing = stats.questionnaire(groups["closing"])
    assert closing["tests"] == []
    rating = stats.questionnaire(groups["rating"])
    assert {(t["a"], t["b"]) for t in rating["tests"]} == {("C1", "C2")}


def test_a_legacy_file_with_answers_without_a_controller_never_compares_them(tmp_path):
    """The old single file does not say the phase; answers without a controller are still
    never a controller called ''."""
    folder = tmp_path / "s"
    folder.mkdir()
    lines = ["participant,trial,controller,Q1,Q2,time_utc"]
    for i, p in enumerate(["P1", "P2", "P3"]):
        lines += [f"{p},1,C1,{i + 2},4,x", f"{p},2,C2,{i + 3},3,x", f"{p},3,,{i + 1},5,x"]
    (folder / "responses.csv").write_text("\n".join(lines) + "\n")
    data = load([folder / "responses.csv"])
    res = report.analyse(data)
    tests = res.summary["questionnaire"]["tests"]
    assert {(t["a"], t["b"]) for t in tests} == {("C1", "C2")}
    groups = [p["phase"] for p in res.summary["questionnaire"]["phases"]]
    assert groups == ["", stats.NO_CONTROLLER]
    without = [d for d in res.summary["questionnaire"]["descriptive"]
               if d["phase"] == stats.NO_CONTROLLER]
    assert [(d["question"], d["n"]) for d in without] == [("Q1", 3), ("Q2", 3)]


def test_the_mcap_export_attaches_every_phases_answers(tmp_path):
    from mcap import reader as mcap_reader

    protocol = _protocol(tmp_path, ["comfort", "trust"], 5, "two_mcap")
    (folder,) = _dry_run(protocol, tmp_path / "s", participants=("P01",))
    out = tmp_path / "s.mcap"
    assert handshake(["export", str(folder), "--to", "mcap", "--out", str(out)]) == 0
    with out.open("rb") as f:
        attached = {a.name: a.data for a in mcap_reader.make_reader(f).iter_attachments()}
    for name in ("responses-first.csv", "responses-second.csv"):
        assert attached[name] == (folder / name).read_bytes()


def test_a_legacy_session_resumed_under_per_phase_files_reads_every_answer_once(tmp_path,
                                                                              capsys):
    """Begun by the old writer (one responses.csv), resumed by the new one (per-phase files
    from then on): both are read, each answer once, under its own phase."""
    protocol = _protocol(tmp_path, ["comfort", "trust"], 5, "resumed")
    (folder,) = _dry_run(protocol, tmp_path / "s", participants=("P01",))
    new = sorted((r.phase, r.trial, tuple(r.answers.items()))
                 for r in load([tmp_path / "s"]).responses)
    first = folder / "responses-first.csv"
    first.rename(folder / "responses.csv")  # the first phase ran before the upgrade
    data = load([tmp_path / "s"])
    assert sorted((r.phase, r.trial, tuple(r.answers.items())) for r in data.responses) == new
