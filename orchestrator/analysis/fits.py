"""Cubic-through-the-origin fits: the FSR calibration (2.6) and the force map (4.5)."""

from __future__ import annotations

import csv
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hardware.fsr.model import FsrConversion, OriginCubic
from orchestrator.analysis.errors import AnalysisInputError
from orchestrator.analysis.readers import TornRowWarning, is_number
from orchestrator.analysis.transient import StepMeans


@dataclass
class CubicFit:
    """``y = a3 x^3 + a2 x^2 + a1 x`` by least squares; R^2 about the mean of y."""

    cubic: OriginCubic
    r2: float
    x: np.ndarray
    y: np.ndarray
    residuals: np.ndarray

    @property
    def coefficients(self) -> list[float]:
        return [self.cubic.a3, self.cubic.a2, self.cubic.a1]

    @property
    def rmse(self) -> float:
        return float(np.sqrt(np.mean(self.residuals**2)))


def fit_origin_cubic(x: np.ndarray, y: np.ndarray) -> CubicFit:
    """Least-squares cubic with no constant term (the curve passes through the origin)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 3:
        raise ValueError(f"a cubic needs at least 3 points, got {len(x)}")
    design = np.column_stack([x**3, x**2, x])
    (a3, a2, a1), *_ = np.linalg.lstsq(design, y, rcond=None)
    cubic = OriginCubic(float(a3), float(a2), float(a1))
    residuals = y - design @ np.array([a3, a2, a1])
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum(residuals**2)) / ss_tot if ss_tot > 0 else float("nan")
    return CubicFit(cubic, r2, x, y, residuals)


# Two FSR 402s read about 0.2-20 N each (docs/hardware.md, "The FSR 402"): above this sum
# F_h is the sensors' saturating part, and a map fitted there would bend on the sensors.
FIT_MAX_F_H_N = 40.0


def force_map_points(means: list[StepMeans], max_force_n: float = FIT_MAX_F_H_N
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(F_h, q_ref - q0) for every participant and step with q_ref >= q0 (4.5) whose mean F_h
    is within the sensors' working range (``max_force_n``).

    F_h is the participant's mean after the transient filter: the participant squeezes back
    with the force felt, so it stands for F_r.
    """
    xs, ys = [], []
    for m in means:
        for r in m.rows:
            if r["q0"] is None or r["level"] < r["q0"] or r["mean_force_n"] > max_force_n:
                continue
            xs.append(r["mean_force_n"])
            ys.append(r["level"] - r["q0"])
    return np.array(xs), np.array(ys)


LOAD_CELL_NAMES = ("load_cell_N", "load_cell_n", "load_cell", "force_N", "F_load_cell")
SUM_NAMES = ("fsr_sum", "FSR_sum", "x", "fsr_sum_g", "x_g")


def gram_force_table(conversion: FsrConversion) -> np.ndarray:
    """Gram-force for each ADC count 0..1023 (a lookup table, so conversion is vectorised)."""
    return np.array([conversion.gram_force(c) for c in range(1024)])


def fsr_calibration_points(path: Path, conversion: FsrConversion) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    """(x = FSR1 + FSR2 in gram-force, load-cell force in N) from one calibration CSV."""
    parts, load = fsr_calibration_parts(path, conversion)
    return np.sum(list(parts.values()), axis=0), load


def fsr_calibration_parts(path: Path, conversion: FsrConversion
                          ) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """({sensor: gram-force}, load-cell force in N) from one calibration CSV: FSR1 and FSR2
    each, or the one FSR-sum column the file has.

    Raw counts (``FSR1_raw``, ``FSR2_raw``) are converted with ``conversion``; otherwise an
    FSR-sum column or ``FSR1``/``FSR2`` columns are taken to be gram-force already.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise AnalysisInputError(path, None, exc.strerror or "cannot read") from exc
    if not text.strip():
        raise AnalysisInputError(path, 1, "empty file")
    lines = text.splitlines()
    header = [h.strip() for h in next(csv.reader(lines[:1]))]
    load = next((n for n in LOAD_CELL_NAMES if n in header), None)
    if load is None:
        raise AnalysisInputError(path, 1, f"missing column: load-cell force ({LOAD_CELL_NAMES[0]})")
    if "FSR1_raw" in header and "FSR2_raw" in header:
        sources = ["FSR1_raw", "FSR2_raw"]
    elif any(n in header for n in SUM_NAMES):
        sources = [next(n for n in SUM_NAMES if n in header)]
    elif "FSR1" in header and "FSR2" in header:
        sources = ["FSR1", "FSR2"]
    else:
        raise AnalysisInputError(path, 1, "missing column: FSR1_raw,FSR2_raw or fsr_sum or "
                                 "FSR1,FSR2")
    idx = [header.index(n) for n in [*sources, load]]
    values = []
    for lineno, row in enumerate(csv.reader(lines[1:]), start=2):
        if not row or not any(c.strip() for c in row):
            continue
        if len(row) < max(idx) + 1 or not all(is_number(row[i]) for i in idx):
            if lineno == len(lines) and not text.endswith("\n"):
                warnings.warn(f"{path}:{lineno}: torn last row dropped", TornRowWarning,
                              stacklevel=2)
                continue
            bad = next(header[i] for i in idx if i >= len(row) or not is_number(row[i]))
            raise AnalysisInputError(path, lineno, f"column {bad!r}: not a number")
        values.append([float(row[i]) for i in idx])
    if not values:
        raise AnalysisInputError(path, 2, "no data rows")
    arr = np.array(values)
    if sources[0] == "FSR1_raw":
        table = gram_force_table(conversion)
        counts = np.clip(arr[:, :2].astype(int), 0, 1023)
        return {"FSR1": table[counts[:, 0]], "FSR2": table[counts[:, 1]]}, arr[:, -1]
    return {n.removesuffix("_raw"): arr[:, i] for i, n in enumerate(sources)}, arr[:, -1]
