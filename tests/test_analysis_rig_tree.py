"""An original-rig tree as the ROS rig left it: experiments told apart, the thesis's 6.1.1
rules reproduced (--recipe thesis), fragments reported, the delay test kept apart."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from orchestrator.cli import main
from orchestrator.simulation.synthetic import write_rig_tree

PARTICIPANTS = ["1", "2", "10", "11", "3"]


@pytest.fixture(scope="module")
def tree(tmp_path_factory) -> tuple[Path, dict]:
    ctrl = tmp_path_factory.mktemp("rig") / "ctrl"
    return ctrl, write_rig_tree(ctrl, PARTICIPANTS)


def _analyze(capsys, ctrl: Path, out: Path, *extra: str) -> dict:
    code = main(["analyze", str(ctrl), "--json", "--no-figures", "--out", str(out), *extra])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def test_thesis_recipe_counts_separators_and_divides_contact_time_by_them(tree, tmp_path,
                                                                           capsys):
    ctrl, files = tree
    trials = files["trials"]
    separators = sum(len(f.stretches) - (0 if f.terminated_last else 1) for f in trials)
    contact_rows = sum(len(s) for f in trials for s in f.stretches)
    trial_means = [np.concatenate([s[:, 0] + s[:, 1] for s in f.stretches]).mean()
                   for f in trials]
    assert any(not f.terminated_last for f in trials)  # the rule must matter
    assert min(len(s) for f in trials for s in f.stretches) == 1  # 1 ms fragments exist
    out = _analyze(capsys, ctrl, tmp_path / "out", "--recipe", "thesis")
    h = out["handshakes"]
    assert h["count"] == separators
    assert h["mean_duration_s"] == pytest.approx(contact_rows / 1000.0 / separators, rel=1e-12)
    assert h["mean_force_n"] == pytest.approx(np.mean(trial_means), rel=1e-9)
    assert h["n_trials"] == len(trials) == 50
    assert out["rules"]["recipe"] == "thesis" and out["rules"]["weight"] == "trials"
    report = (tmp_path / "out" / "report.md").read_text()
    assert "The thesis (6.1.1) reports 1812 handshakes, 2.2 s and 24.8 N" in report
    assert "no transient window applied" in report and "TW =" not in report
    assert out["tw_s"] is None
    assert f"these recordings give {separators}," in report


def test_default_rules_drop_fragments_count_every_stretch_and_weigh_participants(
        tree, tmp_path, capsys):
    ctrl, files = tree
    kept = {p: [] for p in PARTICIPANTS}
    count = 0
    for f in files["trials"]:
        p = f.path.name.split("_")[1]
        for s in f.stretches:
            if len(s) >= 200:  # 0.2 s at 1 kHz
                kept[p].append(s)
                count += 1
    participant_means = [np.concatenate([s[:, 0] + s[:, 1] for s in v]).mean()
                         for v in kept.values()]
    participant_durations = [np.mean([len(s) / 1000.0 for s in v]) for v in kept.values()]
    out = _analyze(capsys, ctrl, tmp_path / "out")
    h = out["handshakes"]
    assert h["count"] == count
    assert h["mean_force_n"] == pytest.approx(np.mean(participant_means), rel=1e-9)
    assert h["mean_duration_s"] == pytest.approx(np.mean(participant_durations), rel=1e-12)
    every = [len(s) for f in files["trials"] for s in f.stretches]
    fr = h["fragments"]
    assert fr["stretches"] == len(every)
    assert fr["at_most_10_ms"] == sum(n <= 10 for n in every)
    assert fr["under_0_1_s"] == sum(n < 100 for n in every)
    assert fr["dropped_short"] == sum(n < 200 for n in every)
    assert fr["shortest_s"] == pytest.approx(0.001)
    report = (tmp_path / "out" / "report.md").read_text()
    assert f"{fr['at_most_10_ms']} of 10 ms or less" in report
    assert "weight `participants` (mean of the per-participant means)" in report


def test_delay_files_are_their_own_experiment_never_a_controller(tree, tmp_path, capsys):
    ctrl, files = tree
    out = _analyze(capsys, ctrl, tmp_path / "out", "--recipe", "thesis")
    assert set(out["handshakes"]["by_controller"]) == {"C1", "C2", "C3", "C4", "C5"}
    for p, row in out["handshakes"]["by_participant"].items():
        assert row["n_trials"] == 5 * 2, p  # 5 controllers x 2 repetitions, no delay files
    delays = files["delays"]
    d = out["delay_test"]
    assert d["files"] == len(delays)
    assert d["count"] == sum(len(f.stretches) for f in delays)
    assert d["fifth_column_constant"] is True
    read = {r["experiment"]: r for r in out["read"]}
    assert read["user-study trials"]["files"] == 50
    assert read["user-study trials"]["rows"] == sum(
        sum(len(s) for s in f.stretches) + len(f.stretches) - (not f.terminated_last)
        for f in files["trials"])
    assert read["delay-preference test"]["files"] == len(delays)
    assert read["q0 search"] == {"experiment": "q0 search", "files": 1, "rows": 24,
                                 "flagged": 0, "skipped": 0}
    skipped = {Path(r["file"]).relative_to(ctrl).as_posix(): r["reason"]
               for r in out["skipped_files"]}
    assert set(skipped) == {"notes.txt", "1/old_run.csv", "6/id_1_n1.csv"}
    assert "not in the controller map" in skipped["6/id_1_n1.csv"]
    assert "--controller-map" in skipped["6/id_1_n1.csv"]
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Delay-preference test (original rig)" in report
    assert "do not record the delay that was tried (their fifth column holds a constant)" \
        in report
    assert "-1.3e+06" in report  # the impossible constant column is flagged
    table = report.split("### By participant")[1].split("\n## ")[0]
    order = [ln.split("|")[1].strip() for ln in table.splitlines() if ln.startswith("| ")][1:]
    assert order == ["1", "2", "3", "10", "11"]  # natural order, not 1, 10, 11, 2


def test_controller_map_relabels_folders_and_the_report_says_so(tree, tmp_path, capsys):
    ctrl, _ = tree
    out = _analyze(capsys, ctrl, tmp_path / "out", "--controller-map",
                   "1=C1,2=C3,3=C2,4=C4,5=C5,6=C6")
    assert set(out["handshakes"]["by_controller"]) == {f"C{k}" for k in range(1, 7)}
    assert out["controller_map"]["2"] == "C3"
    report = (tmp_path / "out" / "report.md").read_text()
    assert "1=C1, 2=C3, 3=C2, 4=C4, 5=C5, 6=C6 (`--controller-map`)" in report


def test_a_bad_controller_map_is_refused(tree, tmp_path, capsys):
    ctrl, _ = tree
    assert main(["analyze", str(ctrl), "--out", str(tmp_path), "--controller-map",
                 "1=C1,2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "FOLDER=CONTROLLER" in err and "'2'" in err


def test_merge_gap_is_refused_on_original_rig_files(tree, tmp_path, capsys):
    ctrl, _ = tree
    assert main(["analyze", str(ctrl), "--out", str(tmp_path), "--merge-gap-s", "0.05"]) == 2
    err = capsys.readouterr().err
    assert "--merge-gap-s cannot apply to original-rig recordings" in err


def test_c2_c3_note_and_figures_on_a_rig_tree(tree, tmp_path, capsys):
    ctrl, _ = tree
    assert main(["analyze", str(ctrl), "--json", "--out", str(tmp_path / "out")]) == 0
    out = json.loads(capsys.readouterr().out)
    (cmp,) = out["force_comparison"]
    assert cmp["note"].startswith("in this data set C2 and C3 have mean F_h")
    report = (tmp_path / "out" / "report.md").read_text()
    assert "- C2 vs C3: in this data set C2 and C3" in report
    assert (tmp_path / "out" / "figures" / "handshakes.png").exists()


def test_an_unreadable_file_is_skipped_in_its_experiments_row_and_the_header_counts_each(
        tmp_path, capsys):
    ctrl = tmp_path / "ctrl"
    files = write_rig_tree(ctrl, ["1", "2"])
    binary = files["trials"][0].path
    binary.write_bytes(bytes(range(256)) * 4)  # no line of it is text
    (ctrl / "6" / "id_1_n1.csv").write_bytes(b"\x00\xff" * 64)  # stray and unreadable
    code = main(["analyze", str(ctrl), "--json", "--no-figures", "--keep-going",
                 "--out", str(tmp_path / "out")])
    out = json.loads(capsys.readouterr().out)
    assert code == 1
    read = {r["experiment"]: (r["files"], r["skipped"]) for r in out["read"]}
    trials, delays = len(files["trials"]), len(files["delays"])
    assert read["user-study trials"] == (trials - 1, 1)
    assert read["delay-preference test"] == (delays, 0)
    assert read["other files"] == (0, 3)
    skipped = [r["file"] for r in out["skipped_files"]]
    assert sorted(skipped) == sorted(set(skipped))  # each file once
    assert sum(n for _, n in read.values()) == len(skipped) == 4
    assert out["trials_by_experiment"] == {"user-study trials": trials - 1,
                                           "delay-preference test": delays}
    head = (tmp_path / "out" / "report.md").read_text().splitlines()[2]
    assert (f"trials read per experiment: user-study trials {trials - 1}, "
            f"delay-preference test {delays};") in head


@pytest.fixture(scope="module")
def unclamped(tmp_path_factory) -> tuple[Path, dict]:
    """A tree whose references are written as the original rig wrote them: q_ref = -20 on
    idle rows, above 19000 in strong grips."""
    ctrl = tmp_path_factory.mktemp("rig_unclamped") / "ctrl"
    return ctrl, write_rig_tree(ctrl, PARTICIPANTS, unclamped=True)


def _outside(files: list) -> tuple[int, int]:
    """(rows with q_ref < 0, rows with q_ref > 19000) over the files' stretches."""
    q = np.concatenate([s[:, 3] for f in files for s in f.stretches])
    return int((q < 0).sum()), int((q > 19000).sum())


def test_unclamped_references_are_read_as_recorded_flagged_and_counted(unclamped, tmp_path,
                                                                       capsys):
    ctrl, files = unclamped
    trials = files["trials"]
    low, high = _outside(trials)
    assert low > 100 and high > 1000  # the rows the rule is about are there
    separators = sum(len(f.stretches) - (0 if f.terminated_last else 1) for f in trials)
    contact_rows = sum(len(s) for f in trials for s in f.stretches)
    trial_means = [np.concatenate([s[:, 0] + s[:, 1] for s in f.stretches]).mean()
                   for f in trials]
    out = _analyze(capsys, ctrl, tmp_path / "out", "--recipe", "thesis")  # exit 0: not refused
    h = out["handshakes"]
    assert h["count"] == separators  # nothing dropped: every row is still there
    assert h["mean_duration_s"] == pytest.approx(contact_rows / 1000.0 / separators, rel=1e-12)
    assert h["mean_force_n"] == pytest.approx(np.mean(trial_means), rel=1e-9)
    read = {r["experiment"]: r for r in out["read"]}
    assert read["user-study trials"]["flagged"] == low + high
    assert read["delay-preference test"]["flagged"] == 0
    assert out["dropped_rows"] == []
    reasons = {}
    for row in out["flagged_rows"]:
        reasons[row["reason"]] = reasons.get(row["reason"], 0) + row["rows"]
    assert reasons == {"q_ref: a closure outside 0-19000 ticks": low + high}
    report = (tmp_path / "out" / "report.md").read_text()
    assert "### Rows read as recorded, flagged" in report
    assert "| flagged |" in report


def test_keep_going_drops_no_unclamped_reference(unclamped, tmp_path, capsys):
    ctrl, _files = unclamped
    plain = _analyze(capsys, ctrl, tmp_path / "a", "--recipe", "thesis")
    code = main(["analyze", str(ctrl), "--json", "--no-figures", "--out", str(tmp_path / "b"),
                 "--recipe", "thesis", "--keep-going"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    kept = json.loads(captured.out)
    for key in ("count", "mean_duration_s", "mean_force_n"):
        assert kept["handshakes"][key] == plain["handshakes"][key]
    assert kept["dropped_rows"] == []


@pytest.mark.parametrize(("value", "why"), [("nan", "is not a finite number"),
                                             ("inf", "is not a finite number"),
                                             ("-3.5000", "is a negative force")])
def test_impossible_forces_in_an_unclamped_tree_stay_refused(unclamped, tmp_path, capsys,
                                                             value, why):
    import shutil

    ctrl = tmp_path / "ctrl"
    shutil.copytree(unclamped[0], ctrl)
    victim = ctrl / "2" / "id_3_n1.csv"
    lines = victim.read_text().splitlines(keepends=True)
    lines[4] = f"{value}, 1.0000, 0.2000, -20, 300\n"
    victim.write_text("".join(lines))
    assert main(["analyze", str(ctrl), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{victim}:5:" in err and why in err and err.count("\n") == 1
