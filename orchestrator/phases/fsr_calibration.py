"""FSR calibration (thesis 2.2.1): a subject grasps and releases the sensorized palm while
FSR1, FSR2 and the load cell are recorded together; ``handshake calibrate fsr`` fits the cubic.

The load cell is either a fourth board channel (converted with ``newton_per_count``) or a
separate file named in the protocol, aligned offline.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

from orchestrator.control.modes import ControlMode, OpenHand
from orchestrator.phases.base import TrialHandler


class FsrCalibration(TrialHandler):
    """One recording run of ``duration_s`` with the hand open."""

    extra_columns = ("load_cell_N",)

    @cached_property  # asked every tick; the plan and spec never change in a trial
    def total_s(self) -> float:
        """The recording's ``duration_s``."""
        return float(self.spec.duration_s)

    def start(self, t: float) -> ControlMode:
        self.t_start = t
        cell = self.spec.load_cell
        if getattr(cell, "file", None):
            self.ctx.note("machine", "load_cell_file", file=cell.file)
        return OpenHand()

    def on_tick(self, rec: Any) -> str | None:
        if rec.inputs.t - self.t_start >= self.total_s - 1e-9:
            return "finish"
        return None

    def extra(self, rec: Any) -> tuple[Any, ...]:
        cell = self.spec.load_cell
        channel = getattr(cell, "channel", None)
        sample = rec.inputs.sample
        if channel is None or sample is None or len(sample.raw) <= channel:
            return ("",)
        return (round(sample.raw[channel] * float(cell.newton_per_count), 4),)

    def status(self) -> str:
        return "recording palm"
