"""q0 calibration (thesis 6.1): find the closure where the robot hand just meets the
participant's hand.

Modes: ``manual`` — the operator jogs the hand closed in coarse and fine steps and confirms;
``auto`` — the hand closes slowly until Contact = 1; ``hand_size`` — the original rig's table
from hand-size code to q0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from orchestrator.control.modes import ControlMode, HoldPosition, Ramp
from orchestrator.phases.base import TrialHandler
from orchestrator.phases.kind import CheckContext, PhaseKind
from orchestrator.spec.defaults import CORE_DEFAULTS
from orchestrator.spec.fragments import DEVICE_Q_MAX, integer, is_integer, positive, tick
from orchestrator.spec.yamldoc import Path_, label

KIND_NAME = "calibrate_q0"


@dataclass(frozen=True, slots=True)
class CalibrateQ0Spec:
    """Find q0: jog (manual), close slowly until contact (auto), or look up a hand size."""

    name: str
    mode: Literal["manual", "auto", "hand_size"]
    coarse_step: int
    fine_step: int
    auto_speed_ticks_per_s: float
    start_q: int
    q_limit: int
    hand_size: int | None  # hand_size mode: None -> the operator types the code at run time
    kind: str = KIND_NAME


class CalibrateQ0(TrialHandler):
    """Finds q0 and hands it to the run context (which stores it for later phases)."""

    extra_columns = ("q_jog",)

    def __init__(self, ctx: Any, plan: Any, spec: Any) -> None:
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

    def on_tick(self, rec: Any) -> str | None:
        self.contact_seen = self.contact_seen or rec.inputs.contact
        if self.mode_name == "hand_size":
            size = self.spec.hand_size
            self._found(int(self.ctx.protocol.calibration.q0_by_hand_size[size]), "hand_size")
            return "finish"
        if self.mode_name == "auto":
            if rec.inputs.contact:
                self._found(int(rec.inputs.q_output), "auto")
                return "finish"
            if rec.inputs.q_output >= self.spec.q_limit - 50:
                self.ctx.fail(f"automatic q0 calibration reached q = {self.spec.q_limit} "
                              "without contact; is the participant's hand in the robot hand?")
        return None

    def on_event(self, event: Any, t: float) -> str | None:
        if self.mode_name != "manual":
            return None
        if event.kind == "jog":
            self.q = min(max(self.q + float(event.value), 0.0), float(self.spec.q_limit))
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

    def extra(self, rec: Any) -> tuple[Any, ...]:
        return (round(self.q),)

    def _found(self, q0: int, how: str) -> None:
        self.outcome.details.update(q0=q0, method=how)
        self.ctx.set_q0(q0, how)

    def status(self) -> str:
        if self.unconfirmed is not None and self.unconfirmed == round(self.q):
            return f"no contact seen: c again keeps q0 = {self.unconfirmed}"
        return f"{self.mode_name} q={self.q:.0f}"


class CalibrateQ0Kind(PhaseKind):
    """q0 calibration (6.1): the closure where the robot hand just meets the participant's."""

    name = KIND_NAME
    title = "q0 calibration (6.1)"
    thesis_section = "6.1"
    spec = CalibrateQ0Spec
    defaults = {"mode": "manual", "coarse_step": 500, "fine_step": 100,
                "auto_speed_ticks_per_s": 1000.0, "start_q": 0, "q_limit": 15000,
                "hand_size": None}
    handler = CalibrateQ0
    provides_q0 = True
    participant = "still"

    def properties(self) -> dict[str, Any]:
        c = self.defaults
        return {
            "mode": {"enum": ["manual", "auto", "hand_size"], "default": c["mode"]},
            "coarse_step": integer("jog step, ticks", c["coarse_step"], minimum=1,
                                   maximum=DEVICE_Q_MAX),
            "fine_step": integer("fine jog step, ticks", c["fine_step"], minimum=1,
                                 maximum=DEVICE_Q_MAX),
            "auto_speed_ticks_per_s": positive("auto: closing speed",
                                               c["auto_speed_ticks_per_s"]),
            "start_q": tick("closure to start from", c["start_q"]),
            "q_limit": tick("never close beyond this while searching", c["q_limit"]),
            "hand_size": {"type": ["integer", "null"], "minimum": 1,
                          "description": "hand_size mode: the code (null: ask)"},
        }

    def check(self, ctx: CheckContext, ph: dict[str, Any], p: Path_) -> None:
        dflt = self.defaults
        for key in ("start_q", "q_limit"):
            ctx.tick(ph.get(key), (*p, key))
        lo, hi = ctx.num(ph, "start_q", dflt["start_q"]), ctx.num(ph, "q_limit", dflt["q_limit"])
        if isinstance(lo, int) and isinstance(hi, int) and lo >= hi:
            ctx.add((*p, "q_limit"), f"{label((*p, 'q_limit'))} {hi} is not above "
                    f"start_q {lo}; allowed: start_q < q_limit")
        size = ph.get("hand_size")
        cal = ctx.data.get("calibration")
        sizes = (cal if isinstance(cal, dict) else {}).get(
            "q0_by_hand_size", CORE_DEFAULTS["calibration"]["q0_by_hand_size"])
        if is_integer(None, size) and isinstance(sizes, dict) and str(size) not in {
                str(k) for k in sizes}:
            ctx.add((*p, "hand_size"), f"hand size {size} is not in "
                    "calibration.q0_by_hand_size; allowed: "
                    f"{', '.join(str(k) for k in sizes)}")
        if "hand_size" in ph and ph.get("mode", dflt["mode"]) != "hand_size":
            ctx.add((*p, "hand_size"), "hand_size is only used with mode: hand_size; "
                    "allowed: remove it, or set mode: hand_size")

    def build(self, values: dict[str, Any]) -> CalibrateQ0Spec:
        v = values
        return CalibrateQ0Spec(
            name=v["name"], mode=v["mode"], coarse_step=v["coarse_step"],
            fine_step=v["fine_step"], auto_speed_ticks_per_s=float(v["auto_speed_ticks_per_s"]),
            start_q=v["start_q"], q_limit=v["q_limit"], hand_size=v["hand_size"],
        )

    def operate(self, op: Any, orch: Any, rec: Any) -> None:
        """Jog closed in coarse steps until contact, back one coarse step, then fine steps
        until contact again, and confirm — as operators do."""
        handler = orch.handler
        if handler is None or handler.mode_name != "manual":
            return
        spec = handler.spec
        if op.memo.get("jog", "coarse") == "coarse":
            if rec.inputs.contact:
                op.send("jog", -float(spec.coarse_step))
                op.memo["jog"] = "fine"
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
