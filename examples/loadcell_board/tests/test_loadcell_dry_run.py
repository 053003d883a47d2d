"""The user study dry-runs on examples/loadcell_board/rig.yaml: the SoftHand emulator and the
load-cell board's in-process emulator behind the production drivers. The trial files keep the
columns of the FSR rig's, and F_h is the simulated palm force each sample converted, to within
the HX711's noise."""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml
from handshake_loadcell_board.emulator import LoadCellEmulator
from handshake_loadcell_board.urls import protocol_loadcellsim

from orchestrator.cli import main
from orchestrator.shipped import protocol_path

RIG = Path(__file__).resolve().parent.parent / "rig.yaml"
COLUMNS = ["FSR1", "FSR2", "FSR3", "q_output", "q_ref", "t", "F_h", "contact", "F_r",
           "current_mA", "FSR1_raw", "FSR2_raw", "FSR3_raw", "seq", "phase", "trial",
           "controller", "t_board_s", "t_sample_s"]
NOISE_MN = 4.4  # the emulated HX711's rms noise at 80 Hz


@pytest.fixture
def truth(monkeypatch: pytest.MonkeyPatch) -> list[dict[int, float]]:
    """For each emulated board the run opens: board microseconds -> the true force (N) the
    board converted then."""
    boards: list[dict[int, float]] = []
    opened = protocol_loadcellsim.board_from_url

    def recording(url: str) -> LoadCellEmulator:
        board = opened(url)
        seen: dict[int, float] = {}
        force: Callable[[float], float] = board.force_n

        def sampled(t: float) -> float:
            f = force(t)
            seen[round((t - board.host_time_of(0)) * 1e6)] = f
            return f

        board.force_n = sampled
        boards.append(seen)
        return board

    monkeypatch.setattr(protocol_loadcellsim, "board_from_url", recording)
    return boards


def short_user_study(tmp_path: Path) -> Path:
    """The shipped user study with one repetition of the five controllers."""
    doc = yaml.safe_load(protocol_path("user_study").read_text())
    study = next(p for p in doc["phases"] if p["kind"] == "user_study")
    study["repetitions"] = 1
    path = tmp_path / "user_study_short.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def test_a_user_study_dry_run_on_the_load_cell_rig_records_the_simulated_force(
        tmp_path: Path, truth: list[dict[int, float]]) -> None:
    sessions = tmp_path / "sessions"
    code = main(["dry-run", str(short_user_study(tmp_path)), "--rig", str(RIG),
                 "--participant", "p02", "--sessions", str(sessions), "--skip-checklist",
                 "--quiet"])
    assert code == 0
    assert len(truth) == 1  # one board, opened once
    seen = truth[0]
    trials = sorted(sessions.glob("p02/*/0[2-9]-user_study-C*.csv"))
    assert len(trials) == 5
    checked, strongest = 0, 0.0
    for path in trials:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            assert reader.fieldnames == COLUMNS
            for row in reader:
                if not row["FSR1_raw"]:
                    continue  # before the first sample
                mn = int(row["FSR1_raw"])
                assert row["F_h"] == str(max(0.0, mn / 1000))  # 566 mN is written 0.566
                assert row["FSR1"] == row["F_h"] and float(row["FSR2"]) == 0.0
                assert float(row["FSR3"]) == 0.0 and row["FSR2_raw"] == row["FSR3_raw"] == ""
                true_n = seen[round(float(row["t_board_s"]) * 1e6)]
                assert abs(mn - 1000 * true_n) <= 6 * NOISE_MN + 0.5, (path.name, row["t"])
                checked += 1
                strongest = max(strongest, true_n)
    assert checked > 5 * 1000 and strongest > 20.0  # real handshakes, not a resting cell


def test_the_rig_file_validates_and_the_user_study_fits_it(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(RIG)]) == 0
    assert "sensors loadcell_board on loadcellsim://rig" in capsys.readouterr().out
    assert main(["validate", "user_study", "--rig", str(RIG)]) == 0


def test_a_phase_that_needs_three_fsr_channels_is_refused_on_the_load_cell_at_validate(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", "fsr_calibration", "--rig", str(RIG)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "needs raw counts on 3 force channels" in err and "loadcell_board" in err
    assert "fsr_calibration.yaml:" in err and "1 channel in newtons" in err
