"""The load cell's model: millinewtons from the board -> the trial file's force columns.

Pure: no I/O. The board already reports force (its sketch applies the cell's scale), so the
host's calibration is a fine correction: ``F_h = scale * (raw / 1000 - tare_n)``, and never
below 0: a palm cannot pull on the cell, so a reading under the tare is the amplifier's noise
around zero (the controllers take ``F_h >= 0``, as the FSR chain gives it; the trial file's raw
column keeps the signed millinewtons). A single channel: FSR1 is ``F_h``, FSR2 and FSR3 are 0.
Contact is ``F_h`` at or above the threshold.
"""

from __future__ import annotations

from collections.abc import Sequence

from handshake_loadcell_board.settings import numbers_for
from orchestrator.api import ForceReading, Param, Settings

MODEL_PARAMS = (
    Param("the cell's reading at rest, subtracted", unit="N", name="tare_n", default=0.0,
          minimum=-1000.0, maximum=1000.0),
    Param("the gain correction a calibration with known weights found", name="scale",
          default=1.0, above=0.0, maximum=10.0),
)
"""What ``calibration: sensor_model:`` of a rig may set for this sensor (docs/devices.md)."""


class LoadCellModel:
    """``evaluate((force_mN,))`` -> ForceReading with ``F_h`` in newtons."""

    __slots__ = ("contact_threshold_n", "scale", "tare_n")

    def __init__(self, tare_n: float = 0.0, scale: float = 1.0,
                 contact_threshold_n: float = 0.1) -> None:
        if not scale > 0.0:
            raise ValueError(f"the load cell's scale must be > 0, got {scale!r}")
        if not contact_threshold_n > 0.0:
            raise ValueError(f"contact threshold must be > 0 N, got {contact_threshold_n!r}")
        self.tare_n = float(tare_n)
        self.scale = float(scale)
        self.contact_threshold_n = float(contact_threshold_n)

    def evaluate(self, raw: Sequence[int]) -> ForceReading:
        """One sample's ``(force_mN,)``. Only the first value is read: before the first
        sample the run evaluates a row of zeros as wide as the FSR board's, which reads 0 N."""
        if not raw:
            raise ValueError("a load-cell sample needs its one channel, got none")
        F_h = self.scale * (raw[0] / 1000 - self.tare_n)  # / 1000: 566 mN is 0.566, not 0.56600..01
        if F_h < 0.0:
            F_h = 0.0
        return ForceReading((F_h, 0.0, 0.0), F_h, F_h >= self.contact_threshold_n)


def model_from(calibration: Settings, contact_threshold_n: float) -> LoadCellModel:
    """The model from a rig's ``calibration: sensor_model:`` mapping (absent keys default; its
    ``source``, the calibration's provenance, is not the model's business)."""
    c = numbers_for(MODEL_PARAMS, calibration, "force sensor 'loadcell_board' model",
                    ignore=("source",))
    return LoadCellModel(c["tare_n"], c["scale"], contact_threshold_n)
