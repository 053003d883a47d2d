"""The manifest's ``clock``: each device's clock fit at the end of each trial.

``manifest["clock"]`` maps a trial's index (as text, JSON's only key type) to one entry per
device that stamps its frames with its own clock, keyed by the device's name::

    "clock": {"3": {"FSR board": {"offset_s": 12.000431, "drift_ppm": 200.4,
                                  "jitter_ms": 0.87, ...}}}

``offset_s`` and ``drift_ppm`` give the trial's ``t_sample_s`` from its ``t_board_s``
(``t_sample_s = offset_s + t_board_s / (1 + drift_ppm * 1e-6)``, hardware/clock_fit.py); a
redone trial's entry is the last attempt's, like its file.
"""

from __future__ import annotations

from typing import Any

from hardware.clock_fit import ClockFit


def device_fits(*devices: Any) -> dict[str, dict[str, float | int]]:
    """``{device name: fit}`` of the devices that have a clock fit by now."""
    out: dict[str, dict[str, float | int]] = {}
    for device in devices:
        fit = getattr(device, "clock_fit", None)
        if isinstance(fit, ClockFit):
            out[str(getattr(device, "device", type(device).__name__))] = fit.as_record()
    return out


def note_trial_clock(manifest: dict[str, Any], trial: int, *devices: Any) -> None:
    """Put the devices' fits for ``trial`` into ``manifest`` (the next manifest write keeps
    them); nothing when no device has a fit."""
    fits = device_fits(*devices)
    if fits:
        clock = manifest.get("clock")
        if not isinstance(clock, dict):
            clock = manifest["clock"] = {}
        clock[str(int(trial))] = fits
