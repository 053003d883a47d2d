"""Session folders with known ground truth: handshakes, transient filter, force map, delays,
and the two calibration commands."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hardware.fsr.model import OriginCubic
from orchestrator.analysis import dataset, fits, handshakes, report, transient
from orchestrator.analysis.dataset import Trial
from orchestrator.cli import main
from orchestrator.simulation.synthetic import (
    TRUE_FORCE_MAP,
    TRUE_FSR_CUBIC,
    likert_answers,
    pseudorandom_levels,
    write_session,
)

CONTROLLERS = ("C1", "C2", "C3", "C4", "C5")
Q0 = {"P01": 8500.0, "P02": 10000.0, "P03": 11000.0}


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> tuple[Path, list]:
    root = tmp_path_factory.mktemp("study") / "sessions"
    rng = np.random.default_rng(11)
    truths = []
    for i, (p, q0) in enumerate(Q0.items()):
        truths.append(write_session(
            root, p, q0, seed=i, controllers=CONTROLLERS, repetitions=2, handshakes=(2, 6),
            pseudorandom=pseudorandom_levels(), pseudorandom_repeats=1, step_repeats=2,
            responses=likert_answers(rng, CONTROLLERS, 3, {"C2": -1.5, "C4": 1.0}),
            delay_s=0.08 + 0.03 * i, delay_in_manifest=(i == 2),
            fsr_calibration_rows=500 if i == 0 else 0))
    return root, truths


@pytest.fixture(scope="module")
def analysed(study):
    root, _ = study
    return report.analyse(dataset.load([root]))


def test_session_handshake_counts_and_durations_are_exact(study):
    root, truths = study
    data = dataset.load([root])
    by_path = {t.path: t for t in data.trials}
    n = 0
    for truth in truths:
        for index, t in truth.handshakes.items():
            (path,) = truth.path.glob(f"{index:02d}-user_study-*.csv")
            trial = by_path[path]
            assert trial.controller == truth.controllers[index]
            h = handshakes.segment(trial)
            assert h.count == t["count"]
            np.testing.assert_allclose(h.durations_s, t["durations_s"], atol=1e-9)
            np.testing.assert_allclose(h.mean_force_n, t["mean_force_n"], rtol=1e-5)
            n += t["count"]
    assert n > 0


def test_summary_counts_only_user_study_handshakes(study, analysed):
    _, truths = study
    hs = analysed.summary["handshakes"]
    assert hs["count"] == sum(t["count"] for tr in truths for t in tr.handshakes.values())
    assert set(hs["by_controller"]) == set(CONTROLLERS)
    assert set(hs["by_participant"]) == set(Q0)


def test_pseudorandom_holds_follow_the_seeded_references(study):
    root, _ = study
    data = dataset.load([root])
    trials = [t for t in data.trials if t.kind == "pseudorandom"]
    assert len(trials) == len(Q0)
    for t in trials:
        holds = transient.find_holds(t)
        assert [h.level for h in holds] == pseudorandom_levels()
        assert all(2.9 <= h.since_s[-1] <= 3.2 for h in holds)


def test_force_map_fit_recovers_the_true_map_within_5_percent(analysed):
    fit = analysed.force_map
    assert fit is not None
    for f in np.linspace(5, 40, 36):
        assert fit.cubic(f) == pytest.approx(TRUE_FORCE_MAP(f), rel=0.05)
    assert analysed.summary["force_map"]["r2"] > 0.99


def test_force_map_uses_only_steps_at_or_above_each_participants_q0(analysed):
    def fitted(r):  # at or above q0, within the sensors' working range
        return r["level"] >= r["q0"] and r["mean_force_n"] <= fits.FIT_MAX_F_H_N

    eligible = [r for r in analysed.step_means["pseudorandom"].rows if fitted(r)]
    assert len(analysed.force_map.x) == len(eligible) + sum(
        1 for r in analysed.step_means["step"].rows if fitted(r))
    assert np.all(analysed.force_map.y >= 0)


def test_std_after_tw_on_a_known_hold_equals_numpy_std_of_the_tail():
    rate = 100.0
    t = np.arange(300) / rate
    rng = np.random.default_rng(2)
    f = np.where(t < 0.6, 30 * (1 - t / 0.6), 5.0) + rng.normal(0, 0.3, len(t))
    q = np.full(len(t), 9000.0)
    trial = Trial(Path("x.csv"), "session", "P", "step", "", 1, f, f > 0.1, rate, t=t, q_ref=q)
    (hold,) = transient.find_holds(trial)
    curve = transient.std_curve(hold, np.array([0.0, 1.0]))
    assert curve[0] == pytest.approx(np.std(f, ddof=1))
    assert curve[1] == pytest.approx(np.std(f[100:], ddof=1))
    res = transient.transient_analysis([hold], "step", 1.0)
    assert res.share_removed == pytest.approx(1 - np.std(f[100:], ddof=1) / np.std(f, ddof=1))


def test_transient_share_removed_and_the_std_curve_falls(analysed):
    tr = analysed.transients["pseudorandom"]
    assert len(tr.steps) == 44
    assert 0.5 < tr.share_removed < 1.0
    assert tr.mean_curve[0] > tr.mean_curve[-1]


def test_participant_average_per_step_is_the_mean_of_participant_means(analysed):
    sm = analysed.step_means["pseudorandom"]
    for a in sm.average[:5]:
        vals = [r["mean_force_n"] for r in sm.rows if r["step"] == a["step"]]
        assert a["mean_force_n"] == pytest.approx(np.mean(vals))
        assert a["n_participants"] == len(Q0)


def test_preferred_delay_from_journal_and_manifest(analysed):
    d = analysed.summary["preferred_delay"]
    expect = {p: 0.08 + 0.03 * i for i, p in enumerate(Q0)}
    got = {p: v["delay_s"] for p, v in d["by_participant"].items()}
    assert got == pytest.approx(expect)
    assert d["by_participant"]["P03"]["source"] == "manifest"
    assert d["mean_s"] == pytest.approx(np.mean(list(expect.values())))


def test_analyze_writes_report_tables_and_figures(study, tmp_path, capsys):
    root, _ = study
    out = tmp_path / "out"
    assert main(["analyze", str(root), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Handshakes" in printed and "force map" in printed
    md = (out / "report.md").read_text()
    for fig in ("force_map.png", "questionnaire.png", "std_vs_tw_pseudorandom.png",
                "step_average_pseudorandom.png", "trace_step.png", "handshakes.png"):
        assert (out / "figures" / fig).stat().st_size > 10_000
        assert f"figures/{fig}" in md
    tables = json.loads((out / "tables" / "tables.json").read_text())
    assert "questionnaire_tests" in tables and len(tables["questionnaire_tests"]) == 50


def test_calibrate_fsr_recovers_the_cubic_and_prints_yaml(study, tmp_path, capsys):
    _, truths = study
    (path,) = truths[0].path.glob("*-fsr_calibration.csv")
    plot = tmp_path / "fsr.png"
    assert main(["calibrate", "fsr", str(path), "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith("calibration: {fsr: {cubic:"))
    coeffs = [float(v) for v in line.split("[")[1].rstrip("]}").split(",")]
    fitted = OriginCubic(*coeffs)
    for x in np.linspace(200, 2000, 10):
        assert fitted(x) == pytest.approx(TRUE_FSR_CUBIC(x), rel=0.02)
    assert "R^2" in out and plot.stat().st_size > 10_000
    import yaml

    assert yaml.safe_load(line)["calibration"]["fsr"]["cubic"] == pytest.approx(coeffs)


def test_calibrate_fsr_accepts_a_plain_sum_and_load_cell_csv(tmp_path, capsys):
    x = np.linspace(0, 2500, 200)
    y = np.array([TRUE_FSR_CUBIC(v) for v in x])
    path = tmp_path / "cal.csv"
    path.write_text("fsr_sum,load_cell_N\n" + "".join(f"{a},{b}\n" for a, b in zip(x, y,
                                                                                strict=True)))
    assert main(["calibrate", "fsr", str(path)]) == 0
    out = capsys.readouterr().out
    assert "calibration: {fsr: {cubic: [2.5e-09, -1.6e-05, 0.045]}}" in out
    assert (tmp_path / "fsr_fit.png").exists()


def test_calibrate_force_map_from_pseudorandom_sessions(study, tmp_path, capsys):
    root, _ = study
    assert main(["calibrate", "force-map", str(root), "--plot", str(tmp_path / "fm.png")]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith("calibration: {force_map:"))
    fitted = OriginCubic(*[float(v) for v in line.split("[")[1].rstrip("]}").split(",")])
    for f in np.linspace(5, 40, 8):
        assert fitted(f) == pytest.approx(TRUE_FORCE_MAP(f), rel=0.05)
