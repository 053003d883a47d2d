"""FSR calibration (thesis 2.2.1): a subject grasps and releases the sensorized palm while
FSR1, FSR2 and the load cell are recorded together; ``handshake calibrate fsr`` fits the cubic.

The load cell is either a fourth board channel (converted with ``newton_per_count``) or a
separate file named in the protocol, aligned offline.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Annotated

from orchestrator.api import (
    JSON,
    Cell,
    ControlMode,
    Needs,
    OpenHand,
    Param,
    PhaseCheck,
    PhaseKind,
    PhaseSpec,
    PlanContext,
    PlanDraft,
    Roles,
    TickRecord,
    TrialHandler,
    label,
)

KIND_NAME = "fsr_calibration"


@dataclass(frozen=True, slots=True, kw_only=True)
class LoadCellSpec:
    """The load cell: a board channel (0-based; 0..2 are the FSRs) or a column of a file."""

    channel: Annotated[int | None, Param(minimum=0, maximum=15)] = 3
    file: Annotated[str | None, Param(min_length=1)] = None
    # counts (channel) or file units -> N; without it 0.1 for a channel, 1.0 for a file
    newton_per_count: Annotated[float, Param("counts or file units -> N", above=0)]
    column: Annotated[str, Param(min_length=1)] = "load_cell_N"


@dataclass(frozen=True, slots=True, kw_only=True)
class FsrCalibrationSpec(PhaseSpec):
    runs: Annotated[int, Param("recordings", minimum=1, maximum=1000)] = 6
    duration_s: Annotated[float, Param("seconds per run", above=0)] = 20.0
    load_cell: Annotated[LoadCellSpec, Param(
        "the reference force: a board channel or a column of a CSV file")]
    kind: str = KIND_NAME


class FsrCalibration(TrialHandler[FsrCalibrationSpec]):
    """One recording run of ``duration_s`` with the hand open."""

    extra_columns = ("load_cell_N",)

    @cached_property  # asked every tick; the plan and spec never change in a trial
    def total_s(self) -> float:
        """The recording's ``duration_s``."""
        return float(self.spec.duration_s)

    def start(self, t: float) -> ControlMode:
        self.t_start = t
        cell = self.spec.load_cell
        if cell.file:
            self.ctx.note("machine", "load_cell_file", file=cell.file)
        return OpenHand()

    def on_tick(self, rec: TickRecord) -> str | None:
        if rec.inputs.t - self.t_start >= self.total_s - 1e-9:
            return "finish"
        return None

    def extra(self, rec: TickRecord) -> tuple[Cell, ...]:
        cell = self.spec.load_cell
        channel = cell.channel
        sample = rec.inputs.sample
        if channel is None or sample is None or len(sample.raw) <= channel:
            return ("",)
        return (round(sample.raw[channel] * float(cell.newton_per_count), 4),)

    def status(self) -> str:
        return "recording palm"


class FsrCalibrationKind(PhaseKind[FsrCalibrationSpec, FsrCalibration]):
    """FSR calibration: grasps of the sensorized palm against the load cell."""

    name = KIND_NAME
    title = "FSR calibration (2.2.1)"
    thesis_section = "2.2.1"
    spec = FsrCalibrationSpec
    handler = FsrCalibration
    # the cubic is fitted to FSR1 + FSR2 in raw counts, with FSR3 streamed beside them
    roles = Roles(behaviour="palm", analysis="fsr", needs=Needs(force_channels=3,
                                                                raw_counts=True))

    def build(self, values: Mapping[str, JSON]) -> FsrCalibrationSpec:
        """A file source has no channel unless one is given; newton_per_count defaults by
        source."""
        given = values.get("load_cell")
        lc = dict(given) if isinstance(given, Mapping) else {}
        if lc.get("file") is not None:
            lc.setdefault("channel", None)
        channel = lc.get("channel", 3)
        if lc.get("newton_per_count") is None:
            lc["newton_per_count"] = 0.1 if channel is not None else 1.0
        return super().build({**values, "load_cell": lc})

    def check_spec(self, spec: FsrCalibrationSpec, at: PhaseCheck) -> None:
        cell, where = spec.load_cell, at.at("load_cell")
        if (cell.file is not None) == (cell.channel is not None):
            at.add(where, f"{label(where)} needs "
                   "exactly one source; allowed: channel: <board channel> or file: <CSV path> "
                   "(with column:)")
        elif cell.channel is not None and cell.channel < 3:
            at.add((*where, "channel"), f"load cell channel {cell.channel} is an FSR "
                   "(channels 0..2); allowed: 3 or above")
        elif (cell.channel is not None and at.sensor_channels is not None
              and cell.channel >= at.sensor_channels):
            channels = at.sensor_channels
            at.add((*where, "channel"), f"load cell channel {cell.channel} is not streamed: "
                   f"the sensor board streams {channels} channels; allowed: a board set to "
                   f"channels: {cell.channel + 1} or more (the rig profile's sensor settings), "
                   f"or channel below {channels}")

    def plans(self, spec: FsrCalibrationSpec, ctx: PlanContext) -> list[PlanDraft]:
        return [PlanDraft(hold_s=spec.duration_s, repetition=r) for r in range(1, spec.runs + 1)]


KIND = FsrCalibrationKind()
