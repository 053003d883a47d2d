"""The orchestrator: one run of a protocol, from the first trial to a closed session folder.

It owns the control loop (the one thread that touches the hardware), the state machine (which
only decides), the session files and the operator input. Every tick the loop calls
``Orchestrator._on_tick`` in its own thread: the row is logged, operator events are applied,
the active trial handler is consulted, and machine triggers fire. The machine's own callbacks
and guards say which state is entered (``run_states.py``); what that asks of the loop is done
after the trigger returns.

Every way out — the normal end, ``x``, Ctrl-C, SIGTERM, an exception, a device fault — ends in
``_finish``: the hand is opened (again), the session's manifest gets its status and reason, and
the journal says who ended the run.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from hardware.base import Clock, DeviceError, Hand, SensorBoard
from hardware.fsr.model import OriginCubic
from orchestrator.control.controllers import controller_from_spec
from orchestrator.control.delay import DelayLine
from orchestrator.control.force_map import ForceMap
from orchestrator.control.guardian_link import guarding
from orchestrator.control.loop import ControlLoop, TickRecord
from orchestrator.control.modes import ControlMode, OpenHand
from orchestrator.control.q0_rules import Q0Rules
from orchestrator.control.release import open_and_release
from orchestrator.control.safety import SafetyEnvelope, SafetyLimits
from orchestrator.control.stall_watch import StallWatch
from orchestrator.core.exit_codes import ExitCode
from orchestrator.devices.chosen import force_model, rig_devices
from orchestrator.operator.inputs import OperatorEvent, OperatorInput
from orchestrator.operator.panel_state import PanelFeed, RunView
from orchestrator.operator.prompts import Questionnaire
from orchestrator.operator.snapshot import SnapshotBox
from orchestrator.phases.base import TrialHandler
from orchestrator.recording.clock_record import note_trial_clock
from orchestrator.recording.session import JOURNAL_SOURCES, store_q0
from orchestrator.run import plugin_faults as faults
from orchestrator.run.machine import (
    COMPLETED,
    FINAL_STATES,
    SETUP,
    RunModel,
    build_machine,
)
from orchestrator.run.run_record import RunRecord
from orchestrator.run.run_states import RunStates

EXIT_OK, EXIT_FAILED = ExitCode.OK, ExitCode.FAILED
EXIT_EMERGENCY, EXIT_INTERRUPTED = ExitCode.EMERGENCY, ExitCode.INTERRUPTED


@dataclass(frozen=True)
class RunOutcome:
    """How a run ended."""

    status: str  # completed | aborted
    reason: str
    exit_code: int
    session_path: Path
    every_trial_done: bool = False  # all trials recorded (an aborted end: only its record failed)


class Orchestrator(RunRecord, RunStates, Q0Rules):
    """Runs the trials of a frozen schedule on a hand and a sensor board."""

    def __init__(
        self,
        *,
        protocol: Any,
        session: Any,
        schedule: Sequence[Any],
        clock: Clock,
        hand: Hand,
        board: SensorBoard,
        inputs: OperatorInput,
        participant: str,
        sessions_root: Path,
        q0: int | None = None,
        box: SnapshotBox | None = None,
        agent: Any = None,
        start_index: int | None = None,
    ) -> None:
        self.protocol = protocol
        self.session = session
        self.schedule = list(schedule)
        self.clock = clock
        self.hand = hand
        self.board = board
        self.inputs = inputs
        self.participant = participant
        self.sessions_root = Path(sessions_root)
        self.q0 = q0
        self.box = box
        self.agent = agent
        self.start_index = start_index

        cal = protocol.calibration
        self.chain = force_model(rig_devices(protocol))  # the sensor kind's model
        self.force_map = ForceMap(OriginCubic(*cal.force_map))
        self.delay = DelayLine(protocol.delay_s)
        s = protocol.safety
        self.envelope = SafetyEnvelope(
            SafetyLimits(
                q_max=s.q_max,
                f_max_n=s.f_max_n,
                rate_limit_ticks_per_s=s.rate_limit_ticks_per_s,
                f_h_trip_n=s.f_h_trip_n,
                current_trip_ma=s.current_trip_ma,
                sensor_watchdog_s=s.sensor_watchdog_s,
            ),
            hand.limits,
        )
        if q0 is not None:
            self.envelope.set_participant(q0, self.force_map)
        self._kinds = dict(zip((p.name for p in protocol.phases), protocol.kinds, strict=True))
        self._controllers = {  # the types of the registry the protocol was built with
            name: controller_from_spec(name, spec.mapping(), protocol.plugins.controllers)
            for name, spec in protocol.controllers.items()
        }
        self._phase_specs = {p.name: p for p in protocol.phases}
        self._plans = {int(p.index): p for p in self.schedule}
        self._in_phase: dict[int, tuple[int, int]] = {}  # trial index -> (k, n) in its phase
        for name in {p.phase_name for p in self.schedule}:
            mine = [int(p.index) for p in self.schedule if p.phase_name == name]
            self._in_phase.update({i: (k + 1, len(mine)) for k, i in enumerate(mine)})

        self.loop = ControlLoop(
            clock=clock,
            rate_hz=protocol.rate_hz,
            hand=hand,
            board=board,
            chain=self.chain,
            delay=self.delay,
            envelope=self.envelope,
            mode=OpenHand(),
            on_tick=self._on_tick,
        )
        self.calls = self.loop.calls  # every hook below is called through it (plugin_faults)
        self.calls.name_of = faults.namer(protocol, protocol.plugins)
        self.model = RunModel(listener=self)  # the machine's callbacks land below
        initial = SETUP
        if start_index is not None:
            plan = self._plans[start_index]
            initial = f"{plan.phase_name}.t{int(plan.index):02d}.ready"
        self.machine = build_machine(self.schedule, self.model, protocol.kind_of, initial)
        self._trigger = faults.trigger_check(self.machine.events)

        # what the machine's callbacks ask of the loop, applied after the trigger returns
        self._changes: list[Callable[[float], None]] = []
        self._journal: list[tuple[str, str, dict[str, Any]]] = []
        self.handler: TrialHandler | None = None
        self.writer: Any = None
        self.questionnaire: Questionnaire | None = None
        self.plan: Any = None
        self.paused = False
        self.completed_trials: list[int] = list(session.manifest.get("completed_trials", []))
        self._end_reason: str | None = None
        self._sensor_lost: str | None = None  # why the sensor heartbeat is stale, while it is
        self._suspended_by: str | None = None  # what suspended the trial waiting in suspended
        self._end_source = "machine"
        self._exit_code = EXIT_OK
        self._stop_lock = threading.Lock()
        self._panel = PanelFeed()  # the live panel's snapshots (operator/panel_state.py)
        self._snapshot_every = max(1, int(protocol.rate_hz // 20))
        self._ticks = 0
        # ready, running, questions or suspended (None outside trials): as the machine enters
        self.sub_state: str | None = "ready" if start_index is not None else None
        self._state_since = 0.0
        self.last_record: TickRecord | None = None
        self._last_handshakes = 0
        self._quit = False  # the operator pressed q: the run ends early with exit code 0
        self.guardian: Any = None  # control.guardian_link.GuardianLink, set by the launch

    # ------------------------------------------------------------------ context for handlers
    def set_mode(self, mode: ControlMode) -> None:
        """Swap the loop's control mode (takes effect next tick)."""
        self.loop.set_mode(mode)

    def set_delay(self, seconds: float) -> None:
        """Move the sensorimotor delay live."""
        self.delay.tau_s = seconds

    def note(self, source: str, event: str, **details: Any) -> None:
        """Queue a journal line (written after the current tick's decisions). A script or the
        dry run's simulated operator acting for the operator is journaled as ``operator``
        with ``by`` naming it."""
        if source not in JOURNAL_SOURCES:
            details = {"by": source, **details}
            source = "operator"
        self._journal.append((source, event, details))

    def update_manifest(self, **changes: Any) -> None:
        """Change the manifest (atomically replaced)."""
        self.session.update_manifest(**changes)

    def controller(self, name: str) -> Any:
        """The controller object named in the protocol."""
        return self._controllers[name]

    def set_q0(self, q0: int, how: str) -> None:
        """Keep q0 for this run, this session and the participant's later sessions."""
        self.q0 = int(q0)
        self.envelope.set_participant(self.q0, self.force_map)
        self.note("operator" if how == "manual" else "loop", "q0_calibrated", q0=self.q0,
                  method=how)
        self.session.update_manifest(q0=self.q0)
        store_q0(self.sessions_root, self.participant, self.q0, how, self.session.path)

    def info(self, field: str) -> str | float | None:
        """The session's participant information ``field`` (RunContext)."""
        value = (self.session.manifest.get("participant_info") or {}).get(field)
        return value if isinstance(value, str | int | float) else None

    def fail(self, reason: str) -> None:
        """End the run as aborted because of ``reason`` (a fault found by the logic)."""
        self._stop("loop", reason, EXIT_FAILED)

    # ------------------------------------------------------------------ the run
    def run(self) -> RunOutcome:
        """Run until the schedule is done or something stops it; always ends in ``_finish``."""
        self.inputs.on_emergency(self._emergency)
        self._hold_reserve()
        try:
            self.session.journal("machine", "run_started", state=self.model.state,
                                 start_index=self.start_index)
            self.session.update_manifest(status="running")
        except OSError as exc:
            self._storage_failed(exc)
            return self._finish(None)
        if self.model.state == SETUP:
            self._fire("go")
        else:
            # a resume starts in its trial's ready: entered as the machine would enter it
            state, index = self.model.state, int(self.start_index or 0)
            self.before_change("resume", state, "resume")
            self.trial_entered(index)
            self.entered("ready")
            self.after_change("resume", state, "resume")
        self._apply_changes(self.clock.now())
        result = None
        watch = StallWatch(self.loop, self.clock, self.envelope.limits.sensor_watchdog_s,
                           lambda why: self._emergency(why, "safety", EXIT_FAILED, (
                               "tick_stalled" if " one tick " in why else "plugin_stalled")),
                           lambda why: faults.take_over(self, why))
        try:
            # the guardian's heartbeat each tick; its trouble takes the x path
            with watch, guarding(self.guardian, self.loop, lambda why, event: self._emergency(
                    why, "safety", EXIT_FAILED, event), self.note, self.update_manifest):
                result = self.loop.run()
        except KeyboardInterrupt:
            self._stop("operator", "interrupted (Ctrl-C)", EXIT_INTERRUPTED)
        except Exception as exc:  # a hook's or our own bug: one line, the traceback in a file
            self._stop("loop", faults.escaped(self, exc), EXIT_FAILED)
        except BaseException as exc:  # the outcome is recorded; then the error goes on
            self._stop("loop", f"exception: {type(exc).__name__}: {exc}", EXIT_FAILED)
            self._finish(None)
            raise
        return self._finish(result)

    def _emergency(self, reason: str, source: str, code: ExitCode | None = None,
                   event: str = "emergency_stop") -> None:
        """The ``x`` path, from any thread: open the hand now, then stop the loop. The tick
        watchdog takes it too (``code`` failed, its own ``event``)."""
        with self.envelope.lock:
            self.envelope.trip(reason, source, self.clock.now())
            try:
                self.hand.open()
            except DeviceError:
                pass  # the loop's exit path tries again and records the failure
        if code is None:
            code = _operator_code(reason)
        self.note(source, event, reason=reason)  # its own event (an LSL marker too)
        self._stop(source, reason, code)

    def _stop(self, source: str, reason: str, code: ExitCode) -> None:
        if self._suspended_by is not None and self._suspended_by not in reason:
            reason = f"{reason} (trial {self.plan.index} suspended: {self._suspended_by})"
        with self._stop_lock:
            if self._end_reason is None:
                self._end_reason = reason
                self._end_source = source
                self._exit_code = code
        self.loop.stop(reason)

    # ------------------------------------------------------------------ per tick
    def _on_tick(self, rec: TickRecord) -> None:
        try:
            self._tick(rec)
        except OSError as exc:  # a session write failed: a fault (run_record.py)
            self._storage_failed(exc)

    def _tick(self, rec: TickRecord) -> None:
        self.last_record = rec
        t = rec.inputs.t
        if self.writer is not None:
            self.writer.write(rec, phase=self.plan.phase_name, trial=self.plan.index,
                              controller=self.handler.controller if self.handler else None,
                              extra=self.calls.call(self.handler, "extra", self.handler.extra,
                                                    rec) if self.handler else ())
        if rec.trip is not None:
            if not self._sensor_lost_on(rec, t):
                self.note("safety" if rec.trip.source == "safety" else rec.trip.source, "trip",
                          reason=rec.trip.reason)
                self._stop(rec.trip.source, rec.trip.reason,
                           _operator_code(rec.trip.reason) if rec.trip.source == "operator"
                           else EXIT_FAILED)
                return
        elif self._sensor_lost is not None and (
            self.board.heartbeat_age() <= self.protocol.safety.sensor_watchdog_s
        ):
            self.note("safety", "sensor_back", was=self._sensor_lost)
            self._sensor_lost = None
        if self.agent is not None:  # the simulated operator runs the kind's own operate()
            self.calls.call(self.agent, "on_tick", self.agent.on_tick, self, rec)
        for event in self.inputs.drain():
            self._on_event(event, t)
        if self.handler is not None and self.sub_state == "running":
            trigger = self.calls.call(self.handler, "on_tick", self.handler.on_tick, rec,
                                      check=self._trigger)
            if trigger:
                self._fire(trigger)
        self._apply_changes(t)
        if self._journal:
            self._flush_journal()
        self._ticks += 1
        if self._ticks % self._snapshot_every == 0:  # a dry run asks the kind's status too:
            view = self.view()  # a fault in it shows here, not first on the rig
            if self.box is not None:
                self.box.value = self._panel.snapshot(view, rec)
        if self.model.state in FINAL_STATES:
            self._stop("machine", "completed" if self.model.state == COMPLETED else
                       (self._end_reason or "aborted"), self._exit_code)

    def _sensor_lost_on(self, rec: TickRecord, t: float) -> bool:
        """A stale sensor heartbeat (the board's port still open) suspends the running trial
        instead of ending the run: the hand is already open (this tick sent 0, and suspended
        runs OpenHand), and only the operator's confirmation, once frames flow again, redoes
        the trial with a fresh envelope. True when the trip was handled so."""
        trip = rec.trip
        if trip is None or trip.source != "safety" or not trip.reason.startswith(
            "sensor heartbeat"
        ) or self._end_reason is not None:
            return False
        with self.envelope.lock:  # the x path trips and opens under this lock
            if self.envelope.tripped is not trip:
                return False
            self.envelope.reset()
        if self._sensor_lost is None:
            self._sensor_lost = trip.reason
            self.note("safety", "sensor_lost", reason=trip.reason, state=self.model.state)
        if self.sub_state == "running":
            self._suspended_by = trip.reason
            self.note("safety", "trial_suspended", trial=self.plan.index, reason=trip.reason)
            self._fire("suspend")
        return True

    def _on_event(self, event: OperatorEvent, t: float) -> None:
        sub = self.sub_state
        if event.kind == "note":
            self.note(event.source, "operator_note", text=str(event.value))
            return
        if event.kind == "pause":
            self.paused = True
            self.note(event.source, "paused")
            return
        if event.kind == "resume":
            self.paused = False
            self.note(event.source, "unpaused")  # "resumed" is `handshake resume`'s
            return
        if event.kind == "quit":  # ends the run early, by choice: no emergency, no failure
            self._quit = True
            self._stop(event.source, "operator ended the run (q)", EXIT_OK)
            return
        if sub in ("ready", "suspended") and event.kind in ("start", "confirm"):
            # the machine's guards of begin and retry, asked first to say why not
            why = (f"sensor board still silent ({self._sensor_lost})" if not self.sensor_present()
                   else "paused: r resumes" if sub == "ready" and not self.not_paused() else None)
            if why is not None:
                self.note(event.source, "start_refused", state=sub, why=why)
            elif sub == "ready":
                self.note(event.source, "trial_start_requested")
                self._fire("begin")
            elif event.kind == "confirm":
                self.note(event.source, "suspension_confirmed")
                self._fire("retry")
        elif sub == "running" and event.kind == "suspend":
            # e.g. the participant pulled out: the hand opens, the trial waits for a confirm
            self._suspended_by = "operator suspended the trial"
            self.note(event.source, "trial_suspended", trial=self.plan.index,
                      reason=self._suspended_by)
            self._fire("suspend")
        elif sub == "running" and self.handler is not None:
            trigger = self.calls.call(self.handler, "on_event", self.handler.on_event, event, t,
                                      check=self._trigger)
            if trigger:
                self._fire(trigger)
        elif sub == "questions" and self.questionnaire is not None:
            self._on_answer(event)

    def _on_answer(self, event: OperatorEvent) -> None:
        q = self.questionnaire
        assert q is not None
        if event.kind in ("answer", "answer_number"):
            # the questionnaire refuses '²' and the like; int() raised
            q.answer(event.value, whole=event.kind == "answer_number")
        elif event.kind == "correct":
            cursor = q.index - 1 if q.pending is None else q.index
            was = q.answers[cursor] if 0 <= cursor < len(q.answers) else None
            if q.correct() and was is not None:
                self.note(event.source, "answer_corrected", trial=self.plan.index,
                          question=q.questions[cursor].id, was=was)
        elif event.kind == "confirm" and q.confirm() and q.complete:
            answers = {k: int(v) for k, v in q.as_dict().items() if v is not None}
            self.session.append_response(self.plan.index, self.plan.controller, answers,
                                         [x.id for x in q.questions], q.scale,
                                         phase=self.plan.phase_name)
            self.note(event.source, "questionnaire_answered", trial=self.plan.index,
                      controller=self.plan.controller, **answers)
            self._trial_done(self.plan)
            self._fire("answered")

    def _fire(self, trigger: str) -> None:
        try:
            getattr(self.model, trigger)()
        except Exception as exc:  # a trigger not valid here is the operator's slip, not a fault
            from transitions import MachineError

            if not isinstance(exc, MachineError):
                raise
            self.note("machine", "ignored_trigger", trigger=trigger, state=self.model.state)

    # ------------------------------------------------------------------ state changes
    def _open_trial(self, t: float) -> None:
        spec = self._phase_specs[self.plan.phase_name]
        cls = self._kinds[self.plan.phase_name].handler
        handler = self.calls.call(cls, "__init__", cls, self, self.plan, spec)
        self.handler = handler
        mode = self.calls.call(handler, "start", handler.start, t, check=faults.mode_check)
        self.writer = self.session.trial_writer(
            int(self.plan.index), self.plan.phase_name, handler.controller,
            extra_columns=handler.extra_columns, motors=getattr(self.hand, "motors", 1),
        )
        self.set_mode(mode)
        self.note("machine", "trial_started", trial=self.plan.index, phase=self.plan.phase_name,
                  kind=self.plan.kind, controller=handler.controller)

    def _close_trial(self, t: float, completed: bool) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
            note_trial_clock(self.session.manifest, self.plan.index, self.board)  # next write
        handler, self.handler = self.handler, None
        if handler is None:
            return
        # the questions screen still shows how many handshakes the trial had
        self._last_handshakes = self._handshakes(handler)
        details = dict(handler.outcome.details)
        self.note("machine", "trial_ended", trial=self.plan.index, completed=completed,
                  duration_s=round(t - handler.t_start, 4), **details)
        if completed and not self._kinds[self.plan.phase_name].questionnaire:
            # a trial with a questionnaire is done once it is answered
            self._trial_done(self.plan)

    def _trial_done(self, plan: Any) -> None:
        if int(plan.index) not in self.completed_trials:
            self.completed_trials.append(int(plan.index))
        self.session.update_manifest(completed_trials=self.completed_trials)

    def _flush_journal(self) -> None:
        pending, self._journal = self._journal, []
        for source, event, details in pending:
            self.session.journal(source, event, **details)

    # ------------------------------------------------------------------ display
    def view(self) -> RunView:
        """The run as the panel may read it (a frozen copy of what it shows)."""
        plan, handler = self.plan, self.handler
        running = handler is not None and self.sub_state == "running"
        status = (self.calls.call(handler, "status", handler.status, check=faults.status_check)
                  if running and handler is not None else self.sub_state or "")
        shown = (self._handshakes(handler) if handler is not None
                 else self._last_handshakes if self.sub_state == "questions" else 0)
        return RunView(plan, handler, self.sub_state, status, shown,
                       self._in_phase[int(plan.index)] if plan is not None else (0, 0),
                       self._state_since, self.questionnaire,
                       self.paused, self.board.stats, self.delay.tau_s,
                       self.loop.stats.late_ticks, self.protocol.safety.f_h_trip_n)

    def _handshakes(self, handler: TrialHandler) -> int:
        """The handler's own count (``TrialHandler.handshake_count``), a bounded call; 0 once
        the run was taken over from a stuck loop thread (its end is written without asking
        plug-in code, which may be stuck too)."""
        if self.calls.parked:
            return 0
        return self.calls.call(handler, "handshake_count", handler.handshake_count,
                               check=faults.count_check)

    # ------------------------------------------------------------------ the end
    def _finish(self, result: Any) -> RunOutcome:
        if result is not None and getattr(result, "error", None) is not None and (
            self._end_reason is None
        ):
            err = result.error
            self._stop("loop", f"exception: {type(err).__name__}: {err}", EXIT_FAILED)
        if result is not None and getattr(result, "trip", None) is not None and (
            self._end_reason is None
        ):
            trip = result.trip
            self._stop(trip.source, trip.reason,
                       _operator_code(trip.reason) if trip.source == "operator" else EXIT_FAILED)
        t = self.clock.now()
        if self.model.state not in FINAL_STATES:
            self._fire("emergency")
            self._apply_changes(t)
        torn = [self.writer.path] if self.writer is not None else []
        if self.writer is not None:
            self._safely(lambda: self._close_trial(t, completed=False))
        opened = open_and_release(self.hand, self.clock, self.note)
        self._release_reserve()  # room for the last words, after a full disk above all
        completed = self.model.state == COMPLETED and self._exit_code == EXIT_OK
        reason = "completed" if completed else (self._end_reason or "aborted")
        code = EXIT_OK if completed or (self._quit and self._exit_code == EXIT_OK) else (
            self._exit_code or EXIT_FAILED)
        self._safely(self._flush_journal)  # what the run queued, before deciding how it ended
        completed, reason, code = self._judge_storage(completed, reason, code)
        status = "completed" if completed else "aborted"
        self.note(self._end_source, "run_ended", status=status, reason=reason,
                  hand_opened=opened, ticks=self.loop.stats.ticks,
                  late_ticks=self.loop.stats.late_ticks)
        self._safely(self._flush_journal)
        faults.write_tracebacks(self)  # what self.calls kept, if anything failed
        status, reason, code = self._write_end(t, status, reason, code, opened, torn, _utc())
        return RunOutcome(status, reason, code, Path(self.session.path),
                          every_trial_done=self.model.state == COMPLETED)


def _operator_code(reason: str) -> ExitCode:
    """An operator's stop: ``x`` 3, a signal 128 + its number, a lost terminal 129."""
    from orchestrator.operator.signals import exit_code_for

    return exit_code_for(reason)


def _utc() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")
