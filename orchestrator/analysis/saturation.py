"""Where an FSR stops following the load: the calibration's samples above that reading are
left out of the fit (pure maths, no I/O).

An FSR 402 saturates (docs/hardware.md, "The FSR 402"): past some force its reading levels
off while the load cell goes on rising. There one reading stands for a wide range of forces,
and a cubic fitted through those samples bends to split the difference (residuals of tens of
newtons). The sign is in the data: sort the samples by load, take the median reading of
each slice of load, and find the slice from which the reading gains less than ``FLAT`` of the
sensitivity (gram-force per newton) it had below, all the way to the highest load. The
sensitivity below is the larger of the mean one from no load and the local one over the last
``LOCAL`` slices. Left out are the samples from that slice's lowest load on, and those that
read at least as high as nearly all of the flat part (``CUT_QUANTILE``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SLICES = 24  # slices of the loaded samples, by load
MIN_PER_SLICE = 8  # fewer loaded samples in all than SLICES * this: nothing is judged
FLAT = 0.25  # a reading that gains less than this share of its sensitivity below is flat
LOCAL = 3  # slices over which the local sensitivity is taken
MIN_SPAN = 0.05  # the flat part must span this share of the load range at least
CUT_QUANTILE = 5.0  # percent: readings at or above this quantile of the flat part's are cut


@dataclass(frozen=True)
class Ceiling:
    """One sensor's saturation: from ``load_n`` on its reading stays near ``reading``."""

    sensor: str
    reading: float  # gram-force at or above which a sample is left out
    load_n: float  # the load from which on a sample is left out

    def covers(self, reading: np.ndarray, load: np.ndarray) -> np.ndarray:
        """Which samples this saturation leaves out."""
        return (np.asarray(reading, float) >= self.reading) | (np.asarray(load, float)
                                                                >= self.load_n)


def find_ceiling(reading: np.ndarray, load: np.ndarray, sensor: str = "") -> Ceiling | None:
    """The reading above which ``reading`` no longer follows ``load``, or None when it
    follows it all the way (or there are too few loaded samples to tell)."""
    reading = np.asarray(reading, float)
    load = np.asarray(load, float)
    loaded = np.isfinite(reading) & np.isfinite(load) & (reading > 0) & (load > 0)
    if int(loaded.sum()) < SLICES * MIN_PER_SLICE:
        return None
    r, f = reading[loaded], load[loaded]
    slices = np.array_split(np.argsort(f, kind="stable"), SLICES)
    r_med = np.array([np.median(r[s]) for s in slices])
    f_med = np.array([np.median(f[s]) for s in slices])
    span = f_med[-1] - f_med[0]
    if not span > 0:
        return None
    for k in range(LOCAL, SLICES - 2):
        below, near = f_med[k] - f_med[0], f_med[k] - f_med[k - LOCAL]
        if not (below > 0 and near > 0) or f_med[-1] - f_med[k] < MIN_SPAN * span:
            continue
        sensitivity = max((r_med[k] - r_med[0]) / below, (r_med[k] - r_med[k - LOCAL]) / near)
        if not sensitivity > 0:
            continue
        gain = r_med[k + 1:] - r_med[k]
        if np.all(gain <= FLAT * sensitivity * (f_med[k + 1:] - f_med[k])):
            flat = np.concatenate(slices[k:])
            return Ceiling(sensor, float(np.percentile(r[flat], CUT_QUANTILE)),
                           float(f[slices[k]].min()))
    return None


def saturated_samples(parts: dict[str, np.ndarray], load: np.ndarray
                      ) -> tuple[np.ndarray, list[Ceiling]]:
    """(mask of the samples at or above some sensor's ceiling, the ceilings found), over each
    sensor's own reading (``parts``: name -> gram-force) against the load."""
    load = np.asarray(load, float)
    mask = np.zeros(len(load), bool)
    found = []
    for name, reading in parts.items():
        ceiling = find_ceiling(reading, load, name)
        if ceiling is not None:
            found.append(ceiling)
            mask |= ceiling.covers(reading, load)
    return mask, found
