"""What the operator's panel shows, built from the run each few ticks: the state path with
trials counted within their phase, the values, the keys that work now and the warnings. The
display (``display.py``) only draws it; the orchestrator only publishes it."""

from __future__ import annotations

from typing import Any

from orchestrator.operator.keys import key_help
from orchestrator.operator.prompts import Questionnaire
from orchestrator.operator.snapshot import Snapshot


def snapshot(orch: Any, rec: Any) -> Snapshot:
    """The panel's state after tick ``rec`` of the run ``orch``."""
    inp = rec.inputs
    f_r = rec.F_r if rec.F_r is not None else 0.0
    orch._trace.append((inp.t, inp.F_h, f_r))
    plan = orch.plan
    handler = orch.handler
    sub = orch._sub()
    path: list[str] = []
    if plan is not None:  # counted within the phase: a study's q0 trial is not trial 1
        k, n = orch._in_phase[int(plan.index)]
        path = [plan.phase_name, f"trial {k}/{n}"]
        if handler is not None and handler.controller:
            path.append(handler.controller)
        path.append(handler.status() if (handler and sub == "running") else (sub or ""))
    total = handler.total_s if (handler and sub == "running") else None
    elapsed = inp.t - (handler.t_start if handler else orch._state_since)
    keys = keys_for(sub, handler, orch.questionnaire)
    stats = orch.board.stats
    warnings = []  # not late ticks: the panel has a counter for them (it was shown twice)
    if orch.paused:  # say it took effect, and how to leave it: Enter does nothing now
        warnings.append("PAUSED: r resumes (Enter does not start a trial while paused)")
        keys = tuple(k for k in keys if k[0] not in ("Enter", "p / r")) + (
            ("r", "resume"),)
    if stats.dropped or stats.corrupt:
        warnings.append(f"sensor frames: {stats.dropped} dropped, {stats.corrupt} corrupt")
    if inp.F_h > 0.8 * orch.protocol.safety.f_h_trip_n:
        warnings.append("F_h near its limit")
    q = orch.questionnaire
    return Snapshot(
        t=inp.t, state_path=tuple(path), phase=plan.phase_name if plan else "",
        trial_index=orch._in_phase[int(plan.index)][0] if plan else 0,
        trial_count=orch._in_phase[int(plan.index)][1] if plan else 0,
        controller=handler.controller if handler else None, F_h=inp.F_h, F_r=rec.F_r,
        q_ref=rec.q_ref, q_output=inp.q_output, current_ma=inp.current_ma,
        contact=inp.contact,
        handshakes=(getattr(getattr(handler, "handshakes", None), "count", 0) if handler
                    else orch._last_handshakes if sub == "questions" else 0),
        phase_elapsed_s=elapsed, phase_total_s=total, delay_s=orch.delay.tau_s,
        late_ticks=orch.loop.stats.late_ticks, dropped_frames=stats.dropped,
        corrupt_frames=stats.corrupt, warnings=tuple(warnings), keys=keys,
        prompt=q.text() if q is not None else None,
        answers=tuple(q.answers) if q is not None else (),
        trace=tuple(orch._trace), message=q.message if q is not None else None,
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
