"""q0 calibration (thesis 6.1): find the closure where the robot hand just meets the
participant's hand.

Modes: ``manual`` — the operator jogs the hand closed in coarse and fine steps and confirms;
``auto`` — the hand closes slowly until Contact = 1; ``hand_size`` — the original rig's table
from hand-size code to q0.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Literal

from orchestrator.api import (
    DEVICE_Q_MAX,
    Cell,
    ControlMode,
    Event,
    HoldPosition,
    InfoField,
    OperateContext,
    Param,
    PhaseCheck,
    PhaseKind,
    PhaseSpec,
    Plan,
    Ramp,
    Roles,
    RunContext,
    TickRecord,
    TrialHandler,
)

KIND_NAME = "calibrate_q0"
HAND_SIZE = "hand_size"  # the participant information asked when the protocol gives none


@dataclass(frozen=True, slots=True, kw_only=True)
class CalibrateQ0Spec(PhaseSpec):
    """Find q0: jog (manual), close slowly until contact (auto), or look up a hand size."""

    mode: Annotated[Literal["manual", "auto", "hand_size"], Param("how q0 is found")] = "manual"
    coarse_step: Annotated[int, Param("jog step, ticks", minimum=1, maximum=DEVICE_Q_MAX)] = 500
    fine_step: Annotated[int, Param("fine jog step, ticks", minimum=1,
                                    maximum=DEVICE_Q_MAX)] = 100
    auto_speed_ticks_per_s: Annotated[float, Param("auto: closing speed", above=0)] = 1000.0
    start_q: Annotated[int, Param("closure to start from", closure=True)] = 0
    q_limit: Annotated[int, Param("never close beyond this while searching", closure=True)] = (
        15000)
    # hand_size mode: None -> the operator types the code at run time
    hand_size: Annotated[int | None, Param("hand_size mode: the code (null: ask)",
                                           minimum=1)] = None
    kind: str = KIND_NAME


class CalibrateQ0(TrialHandler[CalibrateQ0Spec]):
    """Finds q0 and hands it to the run context (which stores it for later phases)."""

    extra_columns = ("q_jog",)

    def __init__(self, ctx: RunContext, plan: Plan, spec: CalibrateQ0Spec) -> None:
        super().__init__(ctx, plan, spec)
        self.q = float(spec.start_q)
        self.mode_name = spec.mode
        self.contact_seen = False  # manual: a q0 confirmed without contact needs a second c
        self.unconfirmed: int | None = None

    @property
    def keys(self) -> tuple[tuple[str, str], ...]:  # type: ignore[override]
        if self.mode_name == "manual":
            return (("] / [", f"close / open {self.spec.coarse_step}"),
                    ("} / {", f"close / open {self.spec.fine_step}"), ("c", "confirm q0"))
        return ()

    def start(self, t: float) -> ControlMode:
        self.t_start = t
        if self.mode_name == "hand_size":
            return HoldPosition(0)
        if self.mode_name == "auto":
            speed = float(self.spec.auto_speed_ticks_per_s)
            return Ramp(self.q, float(self.spec.q_limit), speed, t)
        return HoldPosition(self.q)

    def on_tick(self, rec: TickRecord) -> str | None:
        self.contact_seen = self.contact_seen or rec.inputs.contact
        if self.mode_name == "hand_size":
            given = self.ctx.info(HAND_SIZE) if self.spec.hand_size is None else None
            size = self.spec.hand_size if self.spec.hand_size is not None else (
                int(given) if isinstance(given, int | float) else None)
            table = self.ctx.protocol.calibration.q0_by_hand_size
            if size is None or size not in table:
                self.ctx.fail(f"q0 calibration by hand size: hand size {size} is not in "
                              "calibration.q0_by_hand_size; allowed: "
                              f"{', '.join(map(str, table))} (--info {HAND_SIZE}=CODE)")
                return None
            self._found(int(table[size]), "hand_size")
            return "finish"
        if self.mode_name == "auto":
            if rec.inputs.contact:
                self._found(int(rec.inputs.q_output), "auto")
                return "finish"
            if rec.inputs.q_output >= self.spec.q_limit - 50:
                self.ctx.fail(f"automatic q0 calibration reached q = {self.spec.q_limit} "
                              "without contact; is the participant's hand in the robot hand?")
        return None

    def on_event(self, event: Event, t: float) -> str | None:
        if self.mode_name != "manual":
            return None
        if event.kind == "jog":
            self.q = min(max(self.q + float(event.value or 0.0), 0.0), float(self.spec.q_limit))
            self.ctx.set_mode(HoldPosition(self.q))
            self.ctx.note("operator", "jog", q=self.q, step=event.value)
        elif event.kind == "confirm":
            q0 = int(round(self.q))
            if not self.contact_seen and self.unconfirmed != q0:
                # no sensor ever saw the hands meet: a slip of the key, or a dead sensor
                self.unconfirmed = q0
                self.ctx.note("operator", "q0_confirm_without_contact", q=q0,
                              asked="press c again to keep this q0 although no contact was seen")
                return None
            if not self.contact_seen:
                self.ctx.note("operator", "q0_confirmed_without_contact", q0=q0)
            self._found(q0, "manual")
            return "finish"
        return None

    def extra(self, rec: TickRecord) -> tuple[Cell, ...]:
        return (round(self.q),)

    def _found(self, q0: int, how: str) -> None:
        self.outcome.details.update(q0=q0, method=how)
        self.ctx.set_q0(q0, how)

    def status(self) -> str:
        if self.unconfirmed is not None and self.unconfirmed == round(self.q):
            return f"no contact seen: c again keeps q0 = {self.unconfirmed}"
        return f"{self.mode_name} q={self.q:.0f}"


class CalibrateQ0Kind(PhaseKind[CalibrateQ0Spec, CalibrateQ0]):
    """q0 calibration (6.1): the closure where the robot hand just meets the participant's."""

    name = KIND_NAME
    title = "q0 calibration (6.1)"
    thesis_section = "6.1"
    spec = CalibrateQ0Spec
    handler = CalibrateQ0
    roles = Roles(q0="provides", behaviour="still")

    def check_spec(self, spec: CalibrateQ0Spec, at: PhaseCheck) -> None:
        if spec.start_q >= spec.q_limit:
            at.add("q_limit", f"{at.label}.q_limit {spec.q_limit} is not above start_q "
                   f"{spec.start_q}; allowed: start_q < q_limit")
        sizes = at.ctx.q0_by_hand_size
        if spec.hand_size is not None and sizes and spec.hand_size not in sizes:
            at.add("hand_size", f"hand size {spec.hand_size} is not in "
                   f"calibration.q0_by_hand_size; allowed: {', '.join(str(k) for k in sizes)}")
        cal = at.ctx.data.get("calibration")
        written = isinstance(cal, Mapping) and "q0_by_hand_size" in cal  # else checked there
        if spec.mode == "hand_size" and not written:
            used = [spec.hand_size] if spec.hand_size in sizes else list(sizes)
            high = [s for s in used if s is not None and sizes[s] > at.q_max]
            if high:
                at.add("mode", f"{at.label}: hand size {high[0]} gives q0 {sizes[high[0]]} "
                       f"(calibration.q0_by_hand_size by default), above safety.q_max "
                       f"{at.q_max:g}; allowed: a calibration.q0_by_hand_size with values at "
                       "most safety.q_max, or a higher safety.q_max")
        if "hand_size" in at.written and spec.mode != "hand_size":
            at.add("hand_size", "hand_size is only used with mode: hand_size; allowed: remove "
                   "it, or set mode: hand_size")

    def asks(self, spec: CalibrateQ0Spec) -> tuple[InfoField, ...]:
        """Without ``hand_size:`` the hand-size code is asked for before the session."""
        if spec.mode != "hand_size" or spec.hand_size is not None:
            return ()
        return (InfoField(HAND_SIZE, "hand-size code (calibration.q0_by_hand_size)", min=1,
                          max=99, simulated_by="hand_size"),)

    def operate(self, op: OperateContext[CalibrateQ0], rec: TickRecord) -> None:
        """Jog closed in coarse steps until contact, back one coarse step, then fine steps
        until contact again, and confirm — as operators do."""
        if op.trial.mode_name != "manual":
            return
        spec = op.trial.spec
        if op.scratch.get("jog", "coarse") == "coarse":
            if rec.inputs.contact:
                op.send("jog", -float(spec.coarse_step))
                op.scratch["jog"] = "fine"
                op.wait(3 * op.jog_interval_s)
            else:
                op.send("jog", float(spec.coarse_step))
                op.wait(op.jog_interval_s)
        elif rec.inputs.contact:
            op.send("confirm")
            op.wait(1.0)
        else:
            op.send("jog", float(spec.fine_step))
            op.wait(op.jog_interval_s)


KIND = CalibrateQ0Kind()
