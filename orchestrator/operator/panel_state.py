"""What the operator's panel shows, built from the run each few ticks: the state path with
trials counted within their phase, the values, the keys that work now and the warnings. The
display (``display.py``) only draws it; the orchestrator only publishes it, from a read-only
``RunView`` of itself."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

from orchestrator.operator.keys import key_help
from orchestrator.operator.prompts import Questionnaire
from orchestrator.operator.snapshot import Snapshot

TRACE_POINTS = 200  # the F_h / F_r plot's points (at 20 snapshots a second: the last 10 s)


@dataclass(frozen=True, slots=True)
class RunView:
    """What the panel may read of a run at one tick (``Orchestrator.view``): values, the
    running trial's status, and its handler and questionnaire to ask for keys and prompt."""

    plan: Any  # the trial in progress (a schedule.TrialPlan), None before the first
    handler: Any  # the running trial's TrialHandler, None between trials
    sub_state: str | None  # ready | running | questions | suspended; None outside trials
    status: str  # the running handler's status(), asked once through the run's bounded
    # calls (plug-in code: the panel never calls it), else the sub-state
    handshakes: int  # the trial's handshake_count(), a bounded call; on its questions, the
    # count the trial ended with; else 0
    trial_in_phase: tuple[int, int]  # (k, n): the k-th of the phase's n trials
    state_since: float  # when the current state was entered
    questionnaire: Questionnaire | None
    paused: bool
    sensor_stats: Any  # the board's frame counters (dropped, corrupt)
    delay_s: float
    late_ticks: int
    f_h_trip_n: float  # the safety limit F_h is warned against


class PanelFeed:
    """The panel's snapshots of one run, with the F_h / F_r trace they draw."""

    def __init__(self) -> None:
        self.trace: deque[tuple[float, float, float]] = deque(maxlen=TRACE_POINTS)

    def snapshot(self, view: RunView, rec: Any) -> Snapshot:
        """The panel after tick ``rec``."""
        inp = rec.inputs
        self.trace.append((inp.t, inp.F_h, rec.F_r if rec.F_r is not None else 0.0))
        return snapshot(view, rec, tuple(self.trace))


def snapshot(view: RunView, rec: Any, trace: tuple[tuple[float, float, float], ...] = ()
             ) -> Snapshot:
    """The panel's state after tick ``rec`` of the run seen through ``view``."""
    inp = rec.inputs
    plan = view.plan
    handler = view.handler
    sub = view.sub_state
    path: list[str] = []
    if plan is not None:  # counted within the phase: a study's q0 trial is not trial 1
        k, n = view.trial_in_phase
        path = [plan.phase_name, f"trial {k}/{n}"]
        if handler is not None and handler.controller:
            path.append(handler.controller)
        path.append(view.status)
    total = handler.total_s if (handler and sub == "running") else None
    elapsed = inp.t - (handler.t_start if handler else view.state_since)
    keys = keys_for(sub, handler, view.questionnaire)
    stats = view.sensor_stats
    warnings = []  # not late ticks: the panel has a counter for them (it was shown twice)
    if view.paused:  # say it took effect, and how to leave it: Enter does nothing now
        warnings.append("PAUSED: r resumes (Enter does not start a trial while paused)")
        keys = tuple(k for k in keys if k[0] not in ("Enter", "p / r")) + (
            ("r", "resume"),)
    if stats.dropped or stats.corrupt:
        warnings.append(f"sensor frames: {stats.dropped} dropped, {stats.corrupt} corrupt")
    if inp.F_h > 0.8 * view.f_h_trip_n:
        warnings.append("F_h near its limit")
    q = view.questionnaire
    return Snapshot(
        t=inp.t, state_path=tuple(path), phase=plan.phase_name if plan else "",
        trial_index=view.trial_in_phase[0] if plan else 0,
        trial_count=view.trial_in_phase[1] if plan else 0,
        controller=handler.controller if handler else None, F_h=inp.F_h, F_r=rec.F_r,
        q_ref=rec.q_ref, q_output=inp.q_output, current_ma=inp.current_ma,
        contact=inp.contact,
        handshakes=view.handshakes,
        phase_elapsed_s=elapsed, phase_total_s=total, delay_s=view.delay_s,
        late_ticks=view.late_ticks, dropped_frames=stats.dropped,
        corrupt_frames=stats.corrupt, warnings=tuple(warnings), keys=keys,
        prompt=q.text() if q is not None else None,
        answers=tuple(q.answers) if q is not None else (),
        trace=trace, message=q.message if q is not None else None,
    )


def keys_for(sub: str | None, handler: Any,
              q: Questionnaire | None) -> tuple[tuple[str, str], ...]:
    """The keys that work in sub-state ``sub`` of a trial, ``x`` always first."""
    kinds: list[str] = []
    extra: tuple[tuple[str, str], ...] = ()  # a phase's own keys, the questionnaire's
    if sub == "ready":
        kinds = ["start", "pause_resume"]
    elif sub == "running" and handler is not None:
        extra, kinds = tuple(handler.keys), ["suspend"]
    elif sub == "questions" and q is not None:
        extra = q.keys()
    elif sub == "suspended":
        kinds = ["retry"]
    head, *rest = key_help([*kinds, "note"])
    return (head, *extra, *rest)
