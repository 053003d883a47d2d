"""``force_matching``: the panel shows a target grip force; the participant squeezes the robot
hand to match it and holds it for ``hold_s``, over a list of targets in a seeded order.

The robot hand stays at the participant's ``q0`` (just touching), so what the FSRs read is the
participant's own squeeze. A target is done when ``|F_h - target| <= tolerance_n`` has held for
``hold_s``, or after ``timeout_s``. Every row logs the target, the error and whether it was
matched; the analysis reports, per target, the error while held (mean, SD) and the time to
settle. Grip-force matching is a standard task of human force-perception studies.
"""

from __future__ import annotations

import csv
import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from orchestrator.control.modes import ControlMode, HoldPosition
from orchestrator.phases.base import TrialHandler
from orchestrator.phases.kind import (
    CheckContext,
    PhaseKind,
    PlanContext,
    PlanDraft,
    ReportSection,
)
from orchestrator.spec.fragments import integer, number, positive
from orchestrator.spec.yamldoc import Path_, label

KIND_NAME = "force_matching"


@dataclass(frozen=True, slots=True)
class ForceMatchingSpec:
    """Targets (N) shown one after another in a seeded order, each held ``hold_s``."""

    name: str
    targets_n: tuple[float, ...]
    hold_s: float
    tolerance_n: float
    timeout_s: float
    repeats: int
    seed: int
    rest_s: float
    kind: str = KIND_NAME


class ForceMatchingTrial(TrialHandler):
    """One pass over the targets. ``plan.levels`` holds the targets' indices in shown order."""

    extra_columns = ("target_n", "error_n", "matched")
    keys = (("(none)", "the trial advances by itself"),)

    def __init__(self, ctx: Any, plan: Any, spec: Any) -> None:
        super().__init__(ctx, plan, spec)
        self.order = [float(spec.targets_n[i]) for i in plan.levels]
        self.k = -1  # index into order; -1 = the first rest, len(order) = the last rest
        self.k_since = 0.0
        self.held_since: float | None = None
        self.settle_s: list[float | None] = []
        self._matched = False

    @property
    def target(self) -> float | None:
        """The force shown now, or None while resting."""
        return self.order[self.k] if 0 <= self.k < len(self.order) else None

    def start(self, t: float) -> ControlMode:
        self.t_start = self.k_since = t
        return HoldPosition(self.ctx.require_q0(), name="force-matching")

    def on_tick(self, rec: Any) -> str | None:
        t = rec.inputs.t
        spec = self.spec
        if self.k == -1:
            if t - self.k_since >= spec.rest_s:
                self._next(t)
            return None
        if self.k >= len(self.order):
            return "finish" if t - self.k_since >= spec.rest_s else None
        error = rec.inputs.F_h - self.order[self.k]
        self._matched = abs(error) <= spec.tolerance_n
        if not self._matched:
            self.held_since = None
        elif self.held_since is None:
            self.held_since = t
        if self.held_since is not None and t - self.held_since >= spec.hold_s:
            self.settle_s.append(round(self.held_since - self.k_since, 3))
            self._next(t)
        elif t - self.k_since >= spec.timeout_s:
            self.settle_s.append(None)
            self.ctx.note("loop", "target_timeout", target_n=self.order[self.k])
            self._next(t)
        return None

    def _next(self, t: float) -> None:
        self.k += 1
        self.k_since, self.held_since, self._matched = t, None, False
        if self.target is not None:
            self.ctx.note("loop", "target_shown", target_n=self.target, n=self.k + 1)
        else:
            self.outcome.details.update(targets=self.order, settle_s=self.settle_s)

    def extra(self, rec: Any) -> tuple[Any, ...]:
        target = self.target
        if target is None:
            return (0.0, "", 0)
        return (target, round(rec.inputs.F_h - target, 4), int(self._matched))

    def status(self) -> str:
        target = self.target
        if target is None:
            return "rest"
        return f"squeeze to {target:.1f} N ({self.k + 1}/{len(self.order)})"


class ForceMatchingKind(PhaseKind):
    """Grip-force matching: targets in a seeded order, the same for every participant."""

    name = KIND_NAME
    title = "grip-force matching (example plug-in)"
    spec = ForceMatchingSpec
    defaults = {"targets_n": [5.0, 10.0, 15.0, 20.0], "hold_s": 2.0, "tolerance_n": 1.5,
                "timeout_s": 12.0, "repeats": 1, "rest_s": 1.0}
    handler = ForceMatchingTrial
    needs_q0 = True
    participant = "aim"

    def properties(self) -> dict[str, Any]:
        d = self.defaults
        return {
            "targets_n": {"type": "array", "minItems": 1, "maxItems": 50,
                          "default": d["targets_n"], "items": positive("a target grip force, N")},
            "hold_s": positive("seconds a target must be held", d["hold_s"]),
            "tolerance_n": positive("matched while |F_h - target| is at most this",
                                    d["tolerance_n"]),
            "timeout_s": positive("a target is given up after", d["timeout_s"]),
            "repeats": integer("passes over the targets", d["repeats"], minimum=1, maximum=100),
            "seed": {"type": "integer", "minimum": 0,
                     "description": "fixes the order of the targets; the same for everybody"},
            "rest_s": number("open hand before and after", d["rest_s"], minimum=0),
        }

    def required(self) -> tuple[str, ...]:
        return ("seed",)

    def check(self, ctx: CheckContext, ph: dict[str, Any], p: Path_) -> None:
        trip = ctx.num(ctx.data.get("safety", {}), "f_h_trip_n", 80.0)
        for j, target in enumerate(ph.get("targets_n") or []):
            if ctx.num({"v": target}, "v") is not None and trip and target >= trip:
                ctx.add((*p, "targets_n", j), f"{label((*p, 'targets_n', j))} is {target} N, at "
                        f"or above safety.f_h_trip_n ({trip} N): the hand would open on every "
                        f"match; allowed: below {trip}")
        hold, timeout = ctx.num(ph, "hold_s", 2.0), ctx.num(ph, "timeout_s", 12.0)
        if hold is not None and timeout is not None and hold >= timeout:
            ctx.add((*p, "timeout_s") if "timeout_s" in ph else p,
                    f"{label(p)}: timeout_s {timeout} leaves no time to settle before a "
                    f"{hold} s hold; allowed: more than hold_s")

    def build(self, values: dict[str, Any]) -> ForceMatchingSpec:
        v = values
        return ForceMatchingSpec(
            name=v["name"], targets_n=tuple(float(x) for x in v["targets_n"]),
            hold_s=float(v["hold_s"]), tolerance_n=float(v["tolerance_n"]),
            timeout_s=float(v["timeout_s"]), repeats=int(v["repeats"]), seed=int(v["seed"]),
            rest_s=float(v["rest_s"]))

    def plans(self, spec: Any, ctx: PlanContext) -> list[PlanDraft]:
        order = np.random.default_rng(spec.seed).permutation(len(spec.targets_n))
        return [PlanDraft(levels=tuple(int(i) for i in order), repetition=r)
                for r in range(1, spec.repeats + 1)]

    def operate(self, op: Any, orch: Any, rec: Any) -> None:
        """The participant watches the panel and corrects the squeeze towards the target
        (integral feedback, as a person does)."""
        handler = orch.handler
        target = getattr(handler, "target", None)
        if target is None:
            op.memo["aim"] = 0.0
            op.participant.set_aim(0.0)
            return
        aim = op.memo.get("aim", target)
        aim += 2.0 * (target - rec.inputs.F_h) / orch.protocol.rate_hz
        op.memo["aim"] = max(0.0, aim)
        op.participant.set_aim(op.memo["aim"])

    def report(self, trials: Sequence[Any]) -> list[ReportSection]:
        rows = [r for trial in trials for r in _target_rows(trial)]
        if not rows:
            return []
        by_target: dict[float, list[dict[str, Any]]] = {}
        for r in rows:
            by_target.setdefault(r["target_n"], []).append(r)
        table = []
        for target in sorted(by_target):
            rs = by_target[target]
            settled = [r["settle_s"] for r in rs if r["settle_s"] is not None]
            means = [r["mean_error_n"] for r in rs if r["mean_error_n"] is not None]
            sds = [r["sd_error_n"] for r in rs if r["sd_error_n"] is not None]
            table.append({
                "target_n": target, "n": len(rs), "matched": len(settled),
                "mean_error_n": _mean(means), "sd_error_n": _mean(sds),
                "mean_settle_s": _mean(settled),
            })
        lines = (f"{len(rows)} targets in {len(trials)} trials; the error is F_h - target while "
                 "the target was held (mean of the per-target means and SDs); time to settle is "
                 "from the target's onset to the start of the hold that matched it.",)
        return [ReportSection("Grip-force matching", lines,
                              {"force_matching_by_target": table,
                               "force_matching_targets": rows})]


def _mean(xs: list[float]) -> float | None:
    return round(statistics.fmean(xs), 4) if xs else None


def _target_rows(trial: Any) -> list[dict[str, Any]]:
    """One row per shown target of a trial file: its held error and time to settle."""
    with open(trial.path, newline="", encoding="utf-8") as f:
        # a row cut short (a torn last row after a crash) lacks fields: csv fills them with
        # None; the core's reader drops such a row too, so the rows here are the rows it read
        table = [r for r in csv.DictReader(f) if None not in r.values() and None not in r]
    out: list[dict[str, Any]] = []
    start = 0
    for i in range(1, len(table) + 1):
        if i < len(table) and table[i]["target_n"] == table[start]["target_n"]:
            continue
        seg, start = table[start:i], i
        target = float(seg[0]["target_n"])
        if target <= 0:
            continue
        t = [float(r["t"]) for r in seg]
        held = 0  # the last run of matched rows: the hold that ended the target, if any
        while held < len(seg) and seg[-1 - held]["matched"] == "1":
            held += 1
        errors = [float(r["error_n"]) for r in seg[len(seg) - held:]]
        settle = t[len(seg) - held] - t[0] if held > 1 else None
        out.append({"participant": trial.participant, "trial": trial.index,
                    "target_n": target, "settle_s": None if settle is None else round(settle, 3),
                    "mean_error_n": round(statistics.fmean(errors), 4) if errors else None,
                    "sd_error_n": round(statistics.pstdev(errors), 4) if len(errors) > 1
                    else (0.0 if errors else None),
                    "held_s": round(t[-1] - t[len(seg) - held], 3) if held > 1 else 0.0})
    return [r for r in out if not math.isnan(r["target_n"])]


KIND = ForceMatchingKind()
