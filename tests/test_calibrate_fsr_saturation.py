"""``calibrate fsr`` on a palm pressed past the sensors' saturation: the samples where a
sensor stopped following the load are found, left out of the fit and reported, and the
cubic fitted on the rest is the true one; a calibration that never saturates keeps every
sample."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from hardware.fsr.model import FsrConversion, OriginCubic
from orchestrator.analysis import fits
from orchestrator.analysis.saturation import find_ceiling, saturated_samples
from orchestrator.cli import main
from orchestrator.simulation.synthetic import TRUE_FSR_CUBIC, write_fsr_calibration


def _fitted(out: str) -> OriginCubic:
    line = next(ln for ln in out.splitlines() if ln.startswith("calibration: {fsr: {cubic:"))
    return OriginCubic(*yaml.safe_load(line)["calibration"]["fsr"]["cubic"])


def test_saturated_samples_are_left_out_reported_and_the_true_cubic_fitted(
        tmp_path: Path, capsys) -> None:
    path = tmp_path / "cal.csv"
    onset = write_fsr_calibration(path, saturation_gf=1000.0, max_load_n=90.0)
    assert main(["calibrate", "fsr", str(path), "--plot", str(tmp_path / "fit.png")]) == 0
    out = capsys.readouterr().out
    assert "saturated: FSR1 stops following the load from about" in out
    left = next(ln for ln in out.splitlines() if ln.startswith("left out of the fit:"))
    n_left, n_all = (int(v) for v in left.split(":")[1].split("samples")[0].split(" of "))
    assert n_all == 12000 and 0.3 * n_all < n_left < 0.7 * n_all
    assert f"points: {n_all - n_left}" in out
    fitted = _fitted(out)
    for x in np.linspace(100, 1800, 12):
        assert fitted(x) == pytest.approx(TRUE_FSR_CUBIC(x), rel=0.01, abs=0.05)
    assert float(out.split("RMSE = ")[1].split()[0]) < 0.2  # N, on the samples fitted
    parts, load = fits.fsr_calibration_parts(path, FsrConversion())
    ceiling = find_ceiling(parts["FSR1"], load, "FSR1")
    assert ceiling is not None and 950 < ceiling.reading <= 1000  # the clip, 1000 gf
    assert onset - 1 < ceiling.load_n < onset + 8


def test_the_fit_with_saturated_samples_in_is_what_the_report_avoids(tmp_path: Path) -> None:
    path = tmp_path / "cal.csv"
    write_fsr_calibration(path, saturation_gf=1000.0)
    x, y = fits.fsr_calibration_points(path, FsrConversion())
    blind = fits.fit_origin_cubic(x, y)
    above = x > 1900
    assert blind.residuals[above].max() > 10 and blind.residuals[above].min() < -10
    parts, load = fits.fsr_calibration_parts(path, FsrConversion())
    mask, ceilings = saturated_samples(parts, load)
    kept = fits.fit_origin_cubic(x[~mask], y[~mask])
    assert [c.sensor for c in ceilings] == ["FSR1", "FSR2"]
    assert np.abs(kept.residuals).max() < 1.0


def test_a_calibration_that_never_saturates_keeps_every_sample(tmp_path: Path,
                                                               capsys) -> None:
    path = tmp_path / "cal.csv"
    write_fsr_calibration(path, saturation_gf=5000.0, max_load_n=45.0)
    assert main(["calibrate", "fsr", str(path), "--plot", str(tmp_path / "fit.png")]) == 0
    out = capsys.readouterr().out
    assert "saturated" not in out and "left out" not in out
    assert "points: 12000" in out
    x = np.linspace(0, 2500, 400)  # a plain sum on the curve, flat where the cubic is flat
    assert find_ceiling(x, np.array([TRUE_FSR_CUBIC(v) for v in x])) is None


def test_a_plain_sum_column_is_judged_as_one_reading(tmp_path: Path, capsys) -> None:
    raw = tmp_path / "raw.csv"
    write_fsr_calibration(raw, saturation_gf=1000.0)
    parts, load = fits.fsr_calibration_parts(raw, FsrConversion())
    total = parts["FSR1"] + parts["FSR2"]
    path = tmp_path / "sum.csv"
    path.write_text("fsr_sum,load_cell_N\n" + "".join(
        f"{a:.3f},{b:.1f}\n" for a, b in zip(total, load, strict=True)))
    assert main(["calibrate", "fsr", str(path), "--plot", str(tmp_path / "fit.png")]) == 0
    out = capsys.readouterr().out
    assert "saturated: fsr_sum stops following the load" in out
    fitted = _fitted(out)
    for x in np.linspace(100, 1800, 12):
        assert fitted(x) == pytest.approx(TRUE_FSR_CUBIC(x), rel=0.01, abs=0.05)
