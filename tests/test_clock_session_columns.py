"""The clock in a session folder: t_board_s and t_sample_s after every other trial column, the
board's fit per trial in the manifest, and readers that take sessions with and without them."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestrator.analysis import dataset
from orchestrator.lab.export_mcap import rows
from orchestrator.recording.session import CLOCK_COLUMNS, TRIAL_COLUMNS

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def step_session(tmp_path_factory) -> Path:
    sessions = tmp_path_factory.mktemp("clock") / "sessions"
    proc = subprocess.run(
        [sys.executable, "-m", "orchestrator", "dry-run", str(ROOT / "protocols" / "step.yaml"),
         "--participant", "clk01", "--seed", "3", "--sessions", str(sessions), "--quiet"],
        capture_output=True, text=True, cwd=ROOT, check=True)
    return Path(proc.stdout.strip().splitlines()[-1])


def without_clock_columns(session: Path, to: Path) -> Path:
    """The session as it was recorded before the clock columns existed."""
    shutil.copytree(session, to)
    for f in to.glob("[0-9][0-9]-*.csv"):
        lines = f.read_text(encoding="utf-8").split("\n")
        f.write_text("\n".join(x.rsplit(",", 2)[0] if x else x for x in lines), encoding="utf-8")
    return to


def test_the_clock_columns_come_after_every_other_column(step_session):
    files = sorted(step_session.glob("[0-9][0-9]-*.csv"))
    assert files
    for f in files:
        header = next(csv.reader(f.open(encoding="utf-8")))
        assert header[:len(TRIAL_COLUMNS)] == TRIAL_COLUMNS
        assert header[-2:] == CLOCK_COLUMNS and header[len(TRIAL_COLUMNS):-2] == ["level"]


def test_on_the_simulated_rig_the_board_clock_is_the_hosts(step_session):
    manifest = json.loads((step_session / "manifest.json").read_text())
    clock = manifest["clock"]
    assert sorted(clock, key=int) == [str(i) for i in manifest["completed_trials"]]
    for fits in clock.values():
        fit = fits["FSR board"]
        assert set(fit) >= {"offset_s", "drift_ppm", "jitter_ms"}
        assert fit["drift_ppm"] == pytest.approx(0.0, abs=1e-3)
        assert fit["jitter_ms"] == pytest.approx(0.0, abs=1e-3)
    for f in sorted(step_session.glob("[0-9][0-9]-*.csv")):
        table = list(csv.DictReader(f.open(encoding="utf-8")))
        fit = clock[table[0]["trial"]]["FSR board"]
        for row in table:
            t_board, t_sample = float(row["t_board_s"]), float(row["t_sample_s"])
            assert t_sample == pytest.approx(fit["offset_s"] + t_board, abs=1e-9)
            assert t_sample <= float(row["t"]) + 1e-9  # taken no later than the tick saw it


def test_analysis_reads_sessions_with_and_without_the_clock_columns_alike(step_session,
                                                                           tmp_path):
    old = without_clock_columns(step_session, tmp_path / "old")
    for new_file in sorted(step_session.glob("[0-9][0-9]-*.csv")):
        new = dataset.session_trial(new_file, None)
        before = dataset.session_trial(old / new_file.name, None)
        assert "t_sample_s" in new.columns and "t_sample_s" not in before.columns
        np.testing.assert_array_equal(new.F_h, before.F_h)
        assert new.rate_hz == before.rate_hz
        # the analysis takes the sample times; on the simulated rig they are the ticks'
        np.testing.assert_array_equal(new.t, new.columns["t_sample_s"])
        np.testing.assert_allclose(new.t, before.t, atol=1e-9)


def test_the_mcap_rows_carry_the_clock_columns_and_null_without_them(step_session, tmp_path):
    old = without_clock_columns(step_session, tmp_path / "old")
    sensors, _hand = next(rows(step_session))
    assert isinstance(sensors["t_board_s"], float) and isinstance(sensors["t_sample_s"], float)
    sensors, hand = next(rows(old))
    assert sensors["t_board_s"] is None and sensors["t_sample_s"] is None
    assert "t_sample_s" not in hand["extra"]
