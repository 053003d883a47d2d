"""The original ROS rig's format (docs/design.md): handshake counts, 1 kHz durations,
F_h = FSR1 + FSR2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orchestrator.analysis import dataset, handshakes, readers, report, rules
from orchestrator.cli import main
from orchestrator.simulation.synthetic import format_legacy, legacy_rows, write_legacy_study

#: every stretch a handshake, every sample weighted alike: the rules the truth is written in
RAW = rules.Rules(min_handshake_s=0.0, merge_gap_s=0.0, weight="samples")
RAW_ARGS = ("--min-handshake-s", "0", "--weight", "samples")


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> tuple[Path, dict]:
    root = tmp_path_factory.mktemp("legacy") / "recordings"
    truth = write_legacy_study(root, ["3", "7", "12"], repetitions=2, rows=(150, 900), seed=3)
    return root, truth


def test_legacy_handshake_counts_durations_and_forces_match_truth(study):
    root, truth = study
    data = dataset.load([root])
    assert data.source == readers.LEGACY
    assert len(data.trials) == len(truth)
    for trial in data.trials:
        t = truth[(trial.controller, trial.participant, trial.index)]
        h = handshakes.segment(trial)
        assert h.count == t["count"]
        np.testing.assert_allclose(h.durations_s, t["durations_s"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(h.mean_force_n, t["mean_force_n"], rtol=1e-9)
        assert h.n_contact == t["n_contact"]


def test_legacy_summary_by_controller_is_the_sum_of_its_files(study):
    root, truth = study
    res = report.analyse(dataset.load([root]), rules_=RAW)
    hs = res.summary["handshakes"]
    assert hs["count"] == sum(t["count"] for t in truth.values())
    for c in ("C1", "C5"):
        mine = [t for (cc, _, _), t in truth.items() if cc == c]
        got = hs["by_controller"][c]
        assert got["count"] == sum(t["count"] for t in mine)
        expect = sum(t["force_sum"] for t in mine) / sum(t["n_contact"] for t in mine)
        assert got["mean_force_n"] == pytest.approx(expect, rel=1e-9)
        durations = [d for t in mine for d in t["durations_s"]]
        assert got["mean_duration_s"] == pytest.approx(np.mean(durations), rel=1e-12)


def test_legacy_file_starting_and_ending_with_separator_rows(tmp_path):
    rng = np.random.default_rng(0)
    arr, truth = legacy_rows(rng, 3, 20, 40)
    arr = np.vstack([np.zeros((1, 5)), arr, np.zeros((2, 5))])
    path = tmp_path / "1" / "id_9_n1.csv"
    path.parent.mkdir()
    path.write_text(format_legacy(arr))
    h = handshakes.segment(dataset.legacy_trial(path))
    assert h.count == 3
    np.testing.assert_allclose(h.durations_s, truth["durations_s"])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(1, 60), min_size=0, max_size=12),
       st.floats(0.1, 80, allow_nan=False))
def test_legacy_segmentation_counts_any_run_lengths(tmp_path_factory, lengths, level):
    rows = []
    for k, n in enumerate(lengths):
        rows += [[level, level / 2, 0.3, 9000, 250]] * n
        if k < len(lengths) - 1:
            rows.append([0, 0, 0, 0, 0])
    path = tmp_path_factory.mktemp("h") / "id_1_n1.csv"
    path.write_text(format_legacy(np.array(rows)) if rows else "0.0, 0.0, 0.0, 0, 0\n")
    h = handshakes.segment(dataset.legacy_trial(path))
    assert h.count == len(lengths)
    np.testing.assert_allclose(h.durations_s, np.array(lengths) / 1000.0)
    if lengths:
        f = round(level, 4) + round(level / 2, 4)
        np.testing.assert_allclose(h.mean_force_n, f, rtol=1e-9)


def test_analyze_json_on_a_legacy_folder(study, tmp_path, capsys):
    root, truth = study
    assert main(["analyze", str(root), "--json", "--out", str(tmp_path / "out"), "--pdf",
                 *RAW_ARGS]) == 0
    out = json.loads(capsys.readouterr().out)
    hs = out["handshakes"]
    assert hs["count"] == sum(t["count"] for t in truth.values())
    assert set(hs["by_controller"]) == {"C1", "C2", "C3", "C4", "C5"}
    assert {"count", "mean_duration_s", "mean_force_n"} <= set(hs)
    # C2 vs C3 compared by default; every participant has both -> paired
    cmp = out["force_comparison"][0]
    assert (cmp["a"], cmp["b"]) == ("C2", "C3") and cmp["test"].startswith("paired")
    assert (tmp_path / "out" / "report.md").exists()
    assert (tmp_path / "out" / "tables" / "handshakes_by_controller.csv").exists()
    assert (tmp_path / "out" / "figures" / "handshakes.pdf").exists()


def test_compare_adds_pairs_to_the_default_c2_c3(study, tmp_path, capsys):
    root, _ = study
    assert main(["analyze", str(root), "--json", "--no-figures", "--out", str(tmp_path),
                 "--compare", "C1,C4", "--compare", "C2,C3"]) == 0
    pairs = [(c["a"], c["b"]) for c in json.loads(capsys.readouterr().out)["force_comparison"]]
    assert pairs == [("C2", "C3"), ("C1", "C4")]


def test_many_legacy_files_load_the_same_through_the_worker_pool(tmp_path):
    root = tmp_path / "rec"
    write_legacy_study(root, [str(i) for i in range(8)], repetitions=1, rows=(20, 60), seed=9)
    n_files = 5 * 8
    assert n_files >= dataset.POOL_MIN_FILES
    # two workers asked for: the automatic choice skips the pool on a busy machine
    pooled = dataset.load([root], options=dataset.LoadOptions(workers=2))
    serial = dataset.load([root], options=dataset.LoadOptions(workers=1))
    assert len(pooled.trials) == len(serial.trials) == n_files
    for a, b in zip(pooled.trials, serial.trials, strict=True):
        assert a.path == b.path
        np.testing.assert_array_equal(a.F_h, b.F_h)
        np.testing.assert_array_equal(a.contact, b.contact)


@pytest.mark.slow  # two interpreter start-ups with scipy and matplotlib
def test_a_progress_bar_shows_on_a_terminal_and_not_in_a_pipe(tmp_path):
    import subprocess
    import sys

    import pexpect

    root = tmp_path / "rec"
    write_legacy_study(root, ["1", "2"], repetitions=1, rows=(20, 40), seed=2)
    cmd = [sys.executable, "-m", "orchestrator", "analyze", str(root), "--no-figures",
           "--out", str(tmp_path / "out")]
    child = pexpect.spawn(cmd[0], cmd[1:], encoding="utf-8", timeout=60,
                          dimensions=(40, 120))
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0
    assert "reading recordings" in child.before
    piped = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert piped.returncode == 0
    assert "reading recordings" not in piped.stderr
