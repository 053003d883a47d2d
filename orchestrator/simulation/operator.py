"""The dry run's operator: presses the keys a person at the rig would, through the same
``OperatorInput`` as the keyboard, deciding from the simulated participant's wishes.

It starts each trial after a short pause, jogs the hand closed for q0 in coarse then fine steps,
moves the delay slider the way the participant asks, ends a user-study trial when the
participant has made their handshakes, types the participant's Likert answers (once with a slip
that it corrects, as operators do), and confirms suspensions; a trial suspended
``MAX_SUSPENSIONS`` times in a row, or one that cannot resume within ``MAX_SUSPENDED_S`` (a
sensor that is never fresh enough, say), ends the run with that reason, so a dry run never
spins on it for hours of simulated time.
"""

from __future__ import annotations

from typing import Any

SOURCE = "simulated-operator"
MAX_SUSPENSIONS = 5  # in a row in one trial: a person at the rig would stop there too
MAX_SUSPENDED_S = 60.0  # simulated seconds one suspension may wait for its resume


def start_participant_task(participant: Any, orch: Any, plan: Any, t: float) -> None:
    """Tell the simulated participant what the trial that just started asks of them (the
    behaviour its kind declares, ``Roles.behaviour`` and ``Roles.planned``)."""
    roles = orch.protocol.kind_of(plan.phase_name).roles  # resolved when it was built
    handler = orch.handler
    controller = handler.controller if handler is not None else None
    participant.set_task(roles.behaviour, t, controller=controller, planned=roles.planned)


class Operating:
    """What a kind's ``operate`` sees of the dry run (``orchestrator.api.OperateContext``):
    the running trial's handler, the participant, the delay now, keys to press."""

    def __init__(self, op: SimulatedOperator, orch: Any) -> None:
        self._op, self._orch = op, orch
        self.scratch: dict[str, float | str] = {}
        self.dt_s = 1.0 / float(orch.protocol.rate_hz)

    @property
    def trial(self) -> Any:
        return self._orch.handler

    @property
    def participant(self) -> Any:
        return self._op.participant

    @property
    def delay_s(self) -> float:
        return float(self._orch.delay.tau_s)

    @property
    def jog_interval_s(self) -> float:
        return self._op.jog_interval_s

    @property
    def slider_interval_s(self) -> float:
        return self._op.slider_interval_s

    def send(self, kind: str, value: float | int | str | None = None) -> None:
        self._op.send(kind, value)

    def wait(self, seconds: float) -> None:
        self._op.wait(seconds)


def on_scale(thesis_answers: dict[str, int], count: int, scale: int) -> list[int]:
    """The simulated participant's answers (the thesis's Q1..Q5 on 7 points) for a
    questionnaire of ``count`` questions on ``scale`` points: question k takes the tendency of
    the thesis question in the same place (cycling past the fifth), moved to the scale."""
    base = [int(thesis_answers[k]) for k in sorted(thesis_answers)]
    out = []
    for i in range(count):
        a = base[i % len(base)]
        out.append(a if scale == 7 else 1 + round((a - 1) * (scale - 1) / 6))
    return out


class SimulatedOperator:
    """Drives a run from the simulated participant's decisions, on the run's clock."""

    def __init__(
        self,
        participant: Any,
        *,
        start_pause_s: float = 0.5,
        jog_interval_s: float = 0.3,
        answer_interval_s: float = 0.3,
        slider_interval_s: float = 0.5,
        slip_once: bool = True,
    ) -> None:
        self.participant = participant
        self.start_pause_s = start_pause_s
        self.jog_interval_s = jog_interval_s
        self.answer_interval_s = answer_interval_s
        self.slider_interval_s = slider_interval_s
        self._slip_pending = slip_once
        self._due = 0.0
        self._sub: str | None = None
        self._kind: Any = None  # the running trial's PhaseKind
        self._answers: list[int] = []
        self._typed = 0
        self._scale = 7
        self._orch: Any = None
        self._t = 0.0
        self._operating: Operating | None = None  # what the running trial's kind sees
        self._suspended: tuple[Any, int] = (None, 0)  # (trial index, suspensions in a row)
        self._suspended_at = 0.0  # when the current suspension began

    # The calls a phase kind's ``operate`` makes.
    def send(self, kind: str, value: Any = None) -> None:
        """Press a key: an operator event of ``kind`` (and ``value``)."""
        self._orch.inputs.send(kind, value, source=SOURCE)

    def wait(self, seconds: float) -> None:
        """Do nothing more until ``seconds`` from now."""
        self._due = self._t + seconds

    # Called by the orchestrator after each state change.
    def on_state(self, orch: Any, sub: str, plan: Any) -> None:
        """Note the trial's new sub-state and tell the participant what is happening."""
        t = orch.clock.now()
        self._sub = sub
        self._kind = orch.protocol.kind_of(plan.phase_name) if plan is not None else None
        self._due = t + self.start_pause_s
        if self._sub == "suspended":
            self._suspended_at = t
            self._count_suspension(orch, getattr(plan, "index", None))
        if self._sub == "running":
            start_participant_task(self.participant, orch, plan, t)
            self._operating = Operating(self, orch)
        elif self._sub == "questions":
            spec = orch.protocol.phase(plan.phase_name)
            self._scale = int(spec.scale)
            self._answers = on_scale(self.participant.likert(plan.controller),
                                     len(spec.questions), self._scale)
            self._typed = 0
            self.participant.set_task("idle", t)
        else:
            self.participant.set_task("idle", t)

    def on_tick(self, orch: Any, rec: Any) -> None:
        """Maybe press a key this tick."""
        t = rec.inputs.t
        if t < self._due:
            return
        send = orch.inputs.send
        if self._sub == "ready":
            send("start", source=SOURCE)
            self._due = t + 1.0  # one press; the machine may ignore it while paused
        elif self._sub == "running" and self._kind is not None and orch.handler is not None:
            self._orch, self._t = orch, t
            if self._operating is None:
                self._operating = Operating(self, orch)
            calls = getattr(orch, "calls", None)
            if calls is None:
                self._kind.operate(self._operating, rec)
            else:  # the kind's code: a fault in it names the kind, not the simulated operator
                outer = calls.current
                try:
                    calls.call(orch.handler, "operate", self._kind.operate, self._operating, rec)
                finally:
                    calls.current = outer  # back in the operator's own call
        elif self._sub == "questions":
            self._questions(t, send)
        elif self._sub == "suspended":
            if t - self._suspended_at > MAX_SUSPENDED_S:
                self._give_up(orch, f"{MAX_SUSPENDED_S:g} s without resuming")
                return
            send("confirm", source=SOURCE)
            self._due = t + 1.0

    def _count_suspension(self, orch: Any, trial: Any) -> None:
        """One more suspension of ``trial``; the ``MAX_SUSPENSIONS``-th in a row stops the run
        (the reason names the trial and what suspended it)."""
        last, n = self._suspended
        n = n + 1 if last == trial else 1
        self._suspended = (trial, n)
        if n >= MAX_SUSPENSIONS:
            self._give_up(orch, f"{n} times in a row")

    def _give_up(self, orch: Any, how: str) -> None:
        """Stop the run as a person at the rig would: the hand opens, the reason is said."""
        trial, _n = self._suspended
        why = getattr(orch, "_suspended_by", None) or "suspended"
        orch.inputs.emergency(f"dry run stopped: trial {trial} suspended {how} ({why}); check "
                              "the sensor's frame rate against safety.sensor_watchdog_s",
                              "operator")

    def _questions(self, t: float, send: Any) -> None:
        self._due = t + self.answer_interval_s
        if self._typed < len(self._answers):
            kind = "answer" if self._scale <= 9 else "answer_number"  # one key, or typed
            if self._slip_pending and self._typed == 1:  # the one slip of the run
                wrong = self._scale if self._answers[1] != self._scale else 1
                send(kind, wrong, source=SOURCE)
                send("correct", source=SOURCE)
                self._slip_pending = False
                return
            send(kind, self._answers[self._typed], source=SOURCE)
            self._typed += 1
        else:
            send("confirm", source=SOURCE)
            self._due = t + 1.0
