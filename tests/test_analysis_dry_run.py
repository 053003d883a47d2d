"""Analysis of sessions written by the real session writer in a dry run (the simulator)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from orchestrator.analysis import dataset, handshakes, report
from orchestrator.cli import main

ROOT = Path(__file__).resolve().parent.parent


def _dry_run(tmp_path: Path, name: str, keep: tuple[str, ...], base: str = "full_study.yaml",
             **phase_changes) -> Path:
    protocol = yaml.safe_load((ROOT / "protocols" / base).read_text())
    protocol["name"] = name
    protocol["phases"] = [p for p in protocol["phases"] if p["kind"] in keep]
    for p in protocol["phases"]:
        p.update(phase_changes.get(p["kind"], {}))
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(protocol))
    sessions = tmp_path / "sessions"
    assert main(["dry-run", str(path), "--participant", "simA", "--seed", "3",
                 "--sessions", str(sessions), "--quiet"]) == 0
    (folder,) = (p for p in sessions.glob("simA/*") if p.is_dir())
    return folder


@pytest.mark.slow  # one dry run of a short user study (about 10 s)
def test_handshake_counts_equal_the_journals_handshakes_per_trial(tmp_path):
    folder = _dry_run(tmp_path, "short_study", ("calibrate_q0", "user_study"),
                      user_study={"repetitions": 1})
    events = [json.loads(line) for line in (folder / "journal.jsonl").read_text().splitlines()]
    expected: dict[int, int] = {}
    current = None
    for e in events:
        if e["event"] == "trial_started":
            current = e["trial"]
        elif e["event"] == "trial_ended":
            current = None
        elif e["event"] == "handshake_started" and current is not None:
            expected[current] = expected.get(current, 0) + 1
    data = dataset.load([folder])
    study = [t for t in data.trials if t.kind == "user_study"]
    assert len(study) == 5
    got = {t.index: handshakes.segment(t).count for t in study}
    assert got == {i: expected.get(i, 0) for i in got}
    assert sum(got.values()) > 10
    res = report.analyse(data)
    assert set(res.summary["handshakes"]["by_controller"]) == {"C1", "C2", "C3", "C4", "C5"}
    assert len(res.summary["questionnaire"]["tests"]) == 50


@pytest.mark.slow  # one dry run of one pseudorandom trial (about 6 s)
def test_pseudorandom_dry_run_gives_44_holds_and_a_force_map(tmp_path):
    folder = _dry_run(tmp_path, "short_pr", ("calibrate_q0", "pseudorandom"),
                      pseudorandom={"repeats": 1})
    res = report.analyse(dataset.load([folder]))
    assert res.summary["transient"]["pseudorandom"]["steps"] == 44
    assert 0.3 < res.summary["transient"]["pseudorandom"]["share_removed"] < 1.0
    fit = res.force_map
    # one trial of one participant whose steady grip drifts (docs/simulation.md: TW = 1 s
    # leaves about 37 % of the std), so the 44 step means scatter a little about the map
    assert fit is not None and fit.r2 > 0.95
    assert fit.cubic.is_increasing_on(0.0, float(max(fit.x)))  # over the range it was fitted on


@pytest.mark.slow  # one dry run of the FSR calibration (about 5 s)
def test_calibrate_fsr_on_a_dry_run_recovers_the_simulators_cubic(tmp_path, capsys):
    from hardware.fsr.model import THESIS_FSR_CUBIC, OriginCubic

    folder = _dry_run(tmp_path, "short_fsr", ("fsr_calibration",), "fsr_calibration.yaml",
                      fsr_calibration={"runs": 2})
    capsys.readouterr()
    assert main(["calibrate", "fsr", str(folder), "--plot", str(tmp_path / "fsr.png")]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines()
                if ln.startswith("calibration: {fsr: {cubic:"))
    fitted = OriginCubic(*yaml.safe_load(line)["calibration"]["fsr"]["cubic"])
    for x in (200.0, 800.0, 1500.0, 2000.0):  # gram-force sums the grasps span
        assert fitted(x) == pytest.approx(THESIS_FSR_CUBIC(x), rel=0.02)
