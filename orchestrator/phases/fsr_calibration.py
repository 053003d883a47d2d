"""FSR calibration (thesis 2.2.1): a subject grasps and releases the sensorized palm while
FSR1, FSR2 and the load cell are recorded together; ``handshake calibrate fsr`` fits the cubic.

The load cell is either a fourth board channel (converted with ``newton_per_count``) or a
separate file named in the protocol, aligned offline.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

from orchestrator.control.modes import ControlMode, OpenHand
from orchestrator.phases.base import TrialHandler
from orchestrator.phases.kind import CheckContext, PhaseKind, PlanContext, PlanDraft
from orchestrator.spec.defaults import CORE_DEFAULTS, merged
from orchestrator.spec.fragments import integer, is_integer, obj, positive
from orchestrator.spec.yamldoc import Path_, label

KIND_NAME = "fsr_calibration"
LOAD_CELL_DEFAULTS: dict[str, Any] = {"channel": 3, "file": None, "newton_per_count": None,
                                      "column": "load_cell_N"}


@dataclass(frozen=True, slots=True)
class LoadCellSpec:
    """The load cell: a board channel (0-based; 0..2 are the FSRs) or a column of a file."""

    channel: int | None
    file: str | None
    newton_per_count: float  # counts (channel) or file units -> N
    column: str


@dataclass(frozen=True, slots=True)
class FsrCalibrationSpec:
    name: str
    runs: int
    duration_s: float
    load_cell: LoadCellSpec
    kind: str = KIND_NAME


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


class FsrCalibrationKind(PhaseKind):
    """FSR calibration: grasps of the sensorized palm against the load cell."""

    name = KIND_NAME
    title = "FSR calibration (2.2.1)"
    thesis_section = "2.2.1"
    spec = FsrCalibrationSpec
    defaults = {"runs": 6, "duration_s": 20.0}
    handler = FsrCalibration
    participant = "palm"
    analysis_role = "fsr"

    def properties(self) -> dict[str, Any]:
        fc, lc = self.defaults, LOAD_CELL_DEFAULTS
        return {
            "runs": integer("recordings", fc["runs"], minimum=1, maximum=1000),
            "duration_s": positive("seconds per run", fc["duration_s"]),
            "load_cell": obj(
                {
                    "channel": {"type": ["integer", "null"], "minimum": 0, "maximum": 15,
                                "default": lc["channel"]},
                    "file": {"type": ["string", "null"], "minLength": 1},
                    "newton_per_count": positive("counts or file units -> N"),
                    "column": {"type": "string", "minLength": 1, "default": lc["column"]},
                },
                "the reference force: a board channel or a column of a CSV file",
            ),
        }

    def check(self, ctx: CheckContext, ph: dict[str, Any], p: Path_) -> None:
        lc = ph.get("load_cell")
        lc = lc if isinstance(lc, dict) else {}
        lcp: Path_ = (*p, "load_cell") if "load_cell" in ph else p
        has_file = lc.get("file") is not None
        channel = lc.get("channel", None if has_file else LOAD_CELL_DEFAULTS["channel"])
        if has_file == (channel is not None):
            ctx.add(lcp, f"{label(lcp)} needs exactly one source; allowed: channel: "
                    "<board channel> or file: <CSV path> (with column:)")
        elif is_integer(None, channel):
            hw = ctx.data.get("hardware")
            sensors = hw.get("sensors") if isinstance(hw, dict) else None
            channels = ctx.num(sensors if isinstance(sensors, dict) else {}, "channels",
                               CORE_DEFAULTS["sensors"]["channels"])
            assert isinstance(channel, int)  # is_integer above
            if channel < 3:
                ctx.add((*lcp, "channel"), f"load cell channel {channel} is an FSR "
                        "(channels 0..2); allowed: 3 or above")
            elif is_integer(None, channels) and channel >= channels:
                ctx.add((*lcp, "channel"), f"load cell channel {channel} is not "
                        f"streamed: hardware.sensors.channels is {channels}; allowed: "
                        f"channels: {channel + 1} or more, or channel below {channels}")

    def build(self, values: dict[str, Any]) -> FsrCalibrationSpec:
        v = values
        lc = dict(v.get("load_cell") or {})
        if lc.get("file") is not None:
            lc.setdefault("channel", None)
        lc = merged(LOAD_CELL_DEFAULTS, lc)
        npc = lc["newton_per_count"]
        if npc is None:
            npc = 0.1 if lc["channel"] is not None else 1.0
        return FsrCalibrationSpec(
            name=v["name"], runs=v["runs"], duration_s=float(v["duration_s"]),
            load_cell=LoadCellSpec(channel=lc["channel"], file=lc["file"],
                                   newton_per_count=float(npc), column=lc["column"]),
        )

    def plans(self, spec: Any, ctx: PlanContext) -> list[PlanDraft]:
        return [PlanDraft(hold_s=spec.duration_s, repetition=r) for r in range(1, spec.runs + 1)]


KIND = FsrCalibrationKind()
