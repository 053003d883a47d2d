"""The fast path and a full dry run agree: the same participants and seed give the same
statistics, within the thesis's bands (the fast path skips only the byte-level devices)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from orchestrator.analysis import dataset, report
from orchestrator.cli import main
from orchestrator.protocol import load_protocol
from orchestrator.simulation import bands, population
from orchestrator.simulation.fast_study import dataset as fast_dataset
from orchestrator.simulation.fastsim import FastSession

ROOT = Path(__file__).resolve().parents[1]
PARTICIPANTS = ("P01", "P02", "P03")
SEED = 5


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fastsim")
    proto = yaml.safe_load((ROOT / "protocols" / "full_study.yaml").read_text())
    proto["name"] = "agreement"
    proto["phases"] = [p for p in proto["phases"]
                       if p["kind"] in ("calibrate_q0", "step", "user_study")]
    for p in proto["phases"]:
        if p["kind"] == "step":
            p["repeats"] = 2
        if p["kind"] == "user_study":
            p["repetitions"] = 2
    path = tmp / "agreement.yaml"
    path.write_text(yaml.safe_dump(proto))
    sessions = tmp / "sessions"
    for pid in PARTICIPANTS:
        assert main(["dry-run", str(path), "--participant", pid, "--seed", str(SEED),
                     "--sessions", str(sessions), "--quiet"]) == 0
    full = report.analyse(dataset.load([sessions]))
    protocol = load_protocol(path)
    runs = [FastSession(protocol, population.draw(pid, SEED), order_seed=SEED).run()
            for pid in PARTICIPANTS]
    return full, report.analyse(fast_dataset(runs)), runs, sessions


def test_the_same_questionnaire_answers_and_q0(both):
    full, fast, runs, sessions = both
    assert full.questionnaire["means"] == fast.questionnaire["means"]
    for run in runs:
        (q0_file,) = (sessions / run.participant).glob("q0.json")
        assert str(run.q0) in q0_file.read_text()


def test_the_same_handshake_statistics_within_the_bands(both):
    full, fast, _, _ = both
    f, g = bands.figures(full), bands.figures(fast)
    tolerance = {"handshakes per trial": 1.0, "mean handshake duration (s)": 0.2,
                 "mean F_h (N)": 2.5, "F_h C2 mean (N)": 3.0, "F_h C3 mean (N)": 3.0,
                 "step: share of F_h std removed at TW = 1 s (%)": 10.0}
    for name, tol in tolerance.items():
        assert g[name] == pytest.approx(f[name], abs=tol), name
    for p, v in full.summary["handshakes"]["by_participant"].items():
        w = fast.summary["handshakes"]["by_participant"][p]
        assert w["count"] == pytest.approx(v["count"], abs=max(2, 0.1 * v["count"]))
        assert w["mean_force_n"] == pytest.approx(v["mean_force_n"], rel=0.15)
