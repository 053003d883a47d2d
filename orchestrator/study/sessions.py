"""One participant's session inside a study: start it in the frozen order (or resume the
interrupted one) through the same ``launch`` paths as ``run``, ``dry-run`` and ``resume``,
and run it on the simulated rig for the study's dry run."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.simulation.operator import SimulatedOperator
from orchestrator.study.design import order_sha256
from orchestrator.study.roster import Study, StudyError
from orchestrator.study.state import ParticipantState


@dataclass
class Ran:
    """What one participant's run did (picklable: it comes back from a worker process)."""

    participant: str
    session: str  # relative to the study folder
    status: str
    reason: str
    exit_code: int
    trials_done: int
    sim_s: float
    resumed: bool
    cpu_s: float = 0.0  # CPU time of the run in its process (the bench's load-free figure)
    worker_pid: int = 0


def prepare(study: Study, state: ParticipantState, clock: Any, mode: str,
            info: dict[str, str] | None = None, rig: Any = None,
            cli: dict[str, Any] | None = None, registry: Any = None) -> Any:
    """A launch.Prepared for ``state``: the interrupted session reopened (on its own copy of
    the rig profile), or a new session whose user-study order is the participant's frozen one,
    on ``rig`` (default: the one ``rigfile.locate`` chooses for ``mode``) with the command
    line's ``cli`` values on top. LaunchError becomes StudyError."""
    from orchestrator.run.launch import LaunchError, prepare_new, prepare_resume

    entry = study.participant(state.id)
    try:
        if state.resume is not None:
            prepared = prepare_resume(state.resume, clock, mode, cli=cli, registry=registry)
        else:
            if mode == "dry-run":  # the simulated participant answers about themselves
                from orchestrator.simulation.rig import simulated_answers

                info = simulated_answers(study.protocol_file, state.id, None, info or {},
                                         registry)
            prepared = prepare_new(study.protocol_file, state.id, study.sessions_root, clock,
                                   mode=mode, info=info, controller_order=entry.order or None,
                                   elsewhere="there (a study's sessions stay in its folder)",
                                   rig=rig, cli=cli, registry=registry)
            prepared.session.update_manifest(study={
                "folder": str(study.path.resolve()), "design": study.design,
                "order": entry.order, "order_sha256": order_sha256(entry.id, entry.order)})
    except LaunchError as exc:
        raise StudyError(str(exc), exc.exit_code) from None
    return prepared


def relative(study: Study, path: Path) -> str:
    """``path`` relative to the study folder when inside it."""
    try:
        return str(Path(path).resolve().relative_to(study.path.resolve()))
    except ValueError:
        return str(path)


class ReportingOperator(SimulatedOperator):
    """The simulated operator, telling ``report`` how many trials are done after each state
    change (the keys it presses are the base class's, so the data is the same)."""

    def __init__(self, participant: Any, report: Callable[[int], None]) -> None:
        super().__init__(participant)
        self._report = report

    def on_state(self, orch: Any, sub: str, plan: Any) -> None:
        super().on_state(orch, sub, plan)
        self._report(len(orch.completed_trials))


def run_simulated(study: Study, state: ParticipantState, *, quiet: bool = True,
                  on_trial: Callable[[int], None] | None = None,
                  on_start: Callable[[str], None] | None = None,
                  agent_factory: Callable[[Any], Any] | None = None,
                  realtime: bool = False, realtime_plan: Any = None) -> Ran:
    """Run (or resume) one participant on the simulated rig, on the virtual clock. The
    simulated person is seeded from the participant id only, so where and when it runs
    does not change a byte of the trial files. ``agent_factory(simulated participant)``
    replaces the simulated operator (scripts that press keys of their own); ``realtime``
    paces it at wall-clock speed with the live panel (and the checklist at a terminal);
    ``realtime_plan`` (``preflight.check_host``'s) is recorded and applied as in ``dry-run``."""
    import sys

    from orchestrator.run.rig import run_checklist
    from orchestrator.simulation.rig import SimRunOptions, build_sim_rig, clock_for, run_prepared

    clock = clock_for(realtime)
    prepared = prepare(study, state, clock, "dry-run")
    if realtime_plan is not None:
        realtime_plan.record(prepared.session)
    session = relative(study, prepared.session.path)
    if on_start is not None:
        on_start(session)
    if state.resume is None and realtime and sys.stdin.isatty():
        run_checklist(prepared.session)
    elif state.resume is None:
        run_checklist(prepared.session, skip=True,
                      skip_reason="study dry run: confirmed by the simulated operator")
    rig = build_sim_rig(prepared, clock)
    agent = ReportingOperator(rig.participant, on_trial) if on_trial is not None else None
    if agent_factory is not None:
        agent = agent_factory(rig.participant)
    options = SimRunOptions(realtime=realtime, quiet=quiet, sessions=study.sessions_root,
                            realtime_plan=realtime_plan)
    outcome = run_prepared(prepared, rig, clock, options, agent=agent)
    done = len(prepared.session.manifest.get("completed_trials") or [])
    return Ran(state.id, session, outcome.status, outcome.reason, outcome.exit_code, done,
               float(clock.now()), state.resume is not None)


def journal_start(study: Study, state: ParticipantState, session: str, mode: str) -> None:
    """The study journal's record that ``session`` of ``state`` is about to run."""
    study.journal("session_started", participant=state.id, session=session, mode=mode,
                  resumed=state.resume is not None)


def journal_not_started(study: Study, state: ParticipantState, session: str, mode: str,
                        exc: BaseException) -> None:
    """The end of a session that left before it ran (ports refused, checklist refused,
    Ctrl-C): whether the run kept its folder decides if ``state`` counts it as missing."""
    study.journal("session_ended", participant=state.id, session=session,
                  status="not started", reason=str(exc) or type(exc).__name__, mode=mode,
                  folder_kept=(study.path / session).is_dir())


def run_next_simulated(study: Study, state: ParticipantState, *, quiet: bool = True,
                       agent_factory: Callable[[Any], Any] | None = None,
                       realtime: bool = False, realtime_plan: Any = None) -> Ran:
    """``run_simulated`` with the session's start and end in the study journal."""
    started: list[str] = []

    def on_start(session: str) -> None:
        journal_start(study, state, session, "dry-run")
        started.append(session)

    try:
        ran = run_simulated(study, state, quiet=quiet, agent_factory=agent_factory,
                            realtime=realtime, realtime_plan=realtime_plan,
                            on_start=on_start)
    except BaseException as exc:  # a refused checklist at the terminal and the like
        if started:
            journal_not_started(study, state, started[0], "dry-run", exc)
        raise
    study.journal("session_ended", participant=state.id, session=ran.session,
                  status=ran.status, reason=ran.reason, exit_code=ran.exit_code,
                  trials_done=ran.trials_done, mode="dry-run")
    return ran


# --------------------------------------------------------------------------- worker side

_QUEUE: Any = None


def worker_init(queue: Any) -> None:
    """Pool initializer: the queue progress goes back on. Ctrl-C reaches the whole process
    group: an idle worker ignores it (the parent decides to start nobody new), a running one
    takes the run's emergency path (``launch.signals_to_emergency``), opening the hand."""
    import signal

    global _QUEUE
    _QUEUE = queue
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def worker_run(study_dir: str, state: ParticipantState) -> Ran:
    """A worker process's job: one participant (its state as the parent, which holds the
    lock, saw it), reported on the queue as it goes."""
    from orchestrator.study.roster import load_study

    study = load_study(study_dir)
    participant = state.id
    q = _QUEUE

    def started(session: str) -> None:
        if q is not None:
            q.put(("started", participant, session, os.getpid()))

    def trial(done: int) -> None:
        if q is not None:
            q.put(("trial", participant, done, None))

    cpu0 = time.process_time()
    try:
        ran = run_simulated(study, state, on_trial=trial, on_start=started)
        ran.cpu_s, ran.worker_pid = time.process_time() - cpu0, os.getpid()
        return ran
    except StudyError as exc:
        return Ran(participant, "", "refused", str(exc), exc.exit_code, state.trials_done, 0.0,
                   state.resume is not None)
