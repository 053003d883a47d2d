"""``study dry-run -j N``: every remaining participant on the simulated rig, in N worker
processes, with one progress bar for the whole study.

Each participant runs alone in a worker on its own virtual clock, seeded from its id, so the
trial files do not depend on N or on which worker took whom. Workers are started with
``spawn`` (no state of the parent is copied in); the parent alone writes the study journal,
from the messages the workers send back.
"""

from __future__ import annotations

import multiprocessing as mp
import queue as queue_mod
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

from orchestrator.study.roster import Study
from orchestrator.study.sessions import Ran, worker_init, worker_run
from orchestrator.study.state import ParticipantState

POLL_S = 0.1


@dataclass
class PoolResult:
    """The dry run of a whole study."""

    ran: list[Ran]
    wall_s: float
    jobs: int
    interrupted: bool = False
    errors: dict[str, str] = field(default_factory=dict)

    @property
    def sim_s(self) -> float:
        return sum(r.sim_s for r in self.ran)


def remaining(states: list[ParticipantState]) -> list[ParticipantState]:
    """Who a dry run takes: the aborted (resumed) and the not started, in roster order."""
    return [s for s in states if s.status in ("aborted", "not started")]


def dry_run_study(study: Study, todo: list[ParticipantState], jobs: int, *,
                  progress: Any = None, wall: Callable[[], float] = time.perf_counter
                  ) -> PoolResult:
    """Run ``todo`` in ``jobs`` worker processes; ``progress`` is a rich Progress (or None).
    The wall clock only measures; nothing waits on it."""
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    total = sum(max(0, s.trials_total - s.trials_done) for s in todo)
    base = {s.id: s.trials_done for s in todo}
    done = dict(base)
    task = progress.add_task("study", total=total) if progress is not None else None
    results: dict[str, Ran] = {}
    errors: dict[str, str] = {}
    interrupted = False
    t0 = wall()

    def drain() -> None:
        while True:
            try:
                kind, pid, value, worker = q.get_nowait()
            except queue_mod.Empty:
                return
            if kind == "started":
                st = next(s for s in todo if s.id == pid)
                study.journal("session_started", participant=pid, session=value,
                              mode="dry-run", resumed=st.resume is not None, worker_pid=worker)
            elif kind == "trial":
                done[pid] = max(done[pid], int(value))

    def show() -> None:
        # after every drain and every result: the last result brings no queue message, and
        # the bar must still end at N/N
        if task is not None:
            progress.update(task, completed=sum(done[p] - base[p] for p in done),
                            description=f"study ({len(results)}/{len(todo)} participants)")

    pool = ProcessPoolExecutor(max(1, jobs), mp_context=ctx, initializer=worker_init,
                               initargs=(q,))
    try:
        # at most one participant per worker in flight: after Ctrl-C nobody new is started
        waiting = list(todo)
        futures: dict[Future, ParticipantState] = {}
        pending: set[Future] = set()
        while waiting or pending:
            while waiting and len(pending) < max(1, jobs) and not interrupted:
                st = waiting.pop(0)
                f = pool.submit(worker_run, str(study.path), st)
                futures[f] = st
                pending.add(f)
            if not pending:
                break
            try:
                finished, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
            except KeyboardInterrupt:
                # each running worker got the same SIGINT and is opening its hand and closing
                # its session; start nobody new and collect what they record
                interrupted = True
                continue
            drain()
            for f in finished:
                st = futures[f]
                try:
                    ran = f.result()
                except (BrokenProcessPool, Exception) as exc:  # noqa: B014 - say which
                    errors[st.id] = f"worker failed: {exc!r}"
                    continue
                results[st.id] = ran
                done[st.id] = ran.trials_done
                study.journal("session_ended", participant=st.id, session=ran.session,
                              status=ran.status, reason=ran.reason, exit_code=ran.exit_code,
                              trials_done=ran.trials_done, mode="dry-run")
                if ran.exit_code == 130:
                    interrupted = True
            drain()
            show()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        q.close()
    order = [s.id for s in todo]
    return PoolResult([results[p] for p in order if p in results], wall() - t0, jobs,
                      interrupted, errors)
