"""Real-time runs: ``--rt PRIO``, ``--rt-optional`` and the protocol's ``realtime:`` section,
from the command line to the threads of a running session.

Shared by ``run``, ``dry-run``, ``resume`` (and any later command that starts a session):

    request = RealtimeRequest(rt=80)           # --rt, --rt-optional, --lock-memory, typed
    plan = plan_for(request, protocol)         # checks permission: LaunchError (exit 2) before
                                               # any port opens, or a warning with --rt-optional
    plan.record(session)                       # what was asked, and any refusal, in the manifest
    around = wrap_around(plan, around)         # applies it once setup is done (see ``engaged``)

Once the devices are connected and the operator's terminal is up, ``engaged`` puts the loop
thread (the one that calls ``Orchestrator.run``) on SCHED_FIFO at PRIO, the key reader (which
carries ``x``), the signal and output watches and the sensor reader one above it, keeps the
display at normal priority, pins
the loop to ``cpu``, takes the garbage collector out of the ticks
(``orchestrator.control.gc_pause``), locks memory when asked, and writes what the kernel
actually granted (read back per thread) into the manifest.
"""

from __future__ import annotations

import functools
import os
import threading
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from dataclasses import dataclass, field
from typing import Any

from orchestrator.control import realtime as rt
from orchestrator.control.gc_pause import Collection, TickCollector

KEY_READER_THREAD = "key-reader"
# the threads that take the emergency path: x, a signal, a lost display (thread name -> role)
ABOVE_THE_LOOP = {KEY_READER_THREAD: "key_reader", "signal-watch": "signal_watch",
                  "output-watch": "output_watch"}
DISPLAY_THREAD = "display"


@dataclass(frozen=True)
class RealtimeRequest:
    """What the command line asks for (``--rt PRIO``, ``--rt-optional``, ``--lock-memory``;
    the options are in orchestrator/commands/options.py)."""

    rt: int | None = None
    rt_optional: bool = False
    lock_memory: bool = False


def settings_from(request: RealtimeRequest, protocol: Any,
                  use_protocol: bool = True) -> rt.RealtimeSettings:
    """The protocol's ``realtime:`` settings, overridden by the command line."""
    base = getattr(protocol, "realtime", None) if use_protocol else None
    base = base if isinstance(base, rt.RealtimeSettings) else rt.RealtimeSettings()
    return rt.RealtimeSettings(
        priority=base.priority if request.rt is None else int(request.rt),
        lock_memory=base.lock_memory or request.lock_memory,
        cpu=base.cpu,
    )


@dataclass
class RealtimePlan:
    """What a run will ask the OS for, and what the OS already said it would refuse."""

    settings: rt.RealtimeSettings
    optional: bool = False
    refused: list[str] = field(default_factory=list)

    def record(self, session: Any) -> None:
        """Store the request (and any refusal accepted by --rt-optional) in the manifest."""
        session.update_manifest(realtime=self.manifest())
        if self.refused:
            session.journal("loop", "realtime_refused", problems=self.refused,
                            optional=self.optional)

    def manifest(self, granted: rt.Granted | None = None) -> dict[str, Any]:
        """The manifest's ``realtime`` entry."""
        return {"requested": self.settings.as_dict(), "optional": self.optional,
                "warnings": list(self.refused),
                "granted": granted.as_dict() if granted is not None else None}


def plan_for(request: RealtimeRequest, protocol: Any, *,
             use_protocol: bool = True) -> RealtimePlan | None:
    """Check what the run asks for before anything opens; None when nothing real-time is.

    A refusal raises ``LaunchError`` (exit 2) with the exact way to grant the permission,
    unless ``--rt-optional``: then it is printed as a warning and kept for the manifest."""
    from orchestrator.run.launch import LaunchError

    settings = settings_from(request, protocol, use_protocol)
    if not settings.wanted:
        return None
    optional = request.rt_optional
    refused = rt.refusals(settings)
    problems = [r.text for r in refused]
    plan = RealtimePlan(settings, optional, problems)
    if problems:
        grants = {r.grant for r in refused}
        # how to grant a permission only where the lack of one is the reason
        fix = (rt.grant_fix(settings.priority if "rtprio" in grants else None,
                            "memlock" in grants) if grants - {None} else "")
        text = "\n".join(f"real-time refused: {p}" for p in problems) + (
            "\n" + fix if fix else "")
        if not optional:
            raise LaunchError(f"not started (no port was opened): {text}")
        import sys

        print(f"warning: {text}\n  running without it (--rt-optional); recorded in the "
              "manifest", file=sys.stderr)
    return plan


def wrap_around(plan: RealtimePlan | None,
                around: Callable[[Any], Any] | None) -> Callable[[Any], Any] | None:
    """``execute``'s ``around`` with the real-time measures applied inside it (after the
    panel and key reader have started, so their threads can be given their priorities)."""
    if plan is None:
        return around

    def wrapped(orch: Any) -> AbstractContextManager[None]:
        inner = around(orch) if around is not None else None
        return _both(inner if inner is not None else nullcontext(), plan, orch)

    return wrapped


@contextmanager
def _both(inner: Any, plan: RealtimePlan, orch: Any) -> Iterator[None]:
    with inner, engaged(plan, orch):
        yield


def reader_threads(orch: Any) -> dict[str, int]:
    """Native ids of the threads that must never wait for the loop: the key reader (``x``),
    the signal and output watches (``operator.signals``, ``operator.terminal_watch``) and the
    sensor board's reader."""
    out: dict[str, int] = {}
    for t in threading.enumerate():
        role = ABOVE_THE_LOOP.get(t.name)
        if role is not None and t.native_id is not None:
            out[role] = t.native_id
    thread = getattr(orch.board, "reader_thread", None)
    if thread is not None and thread.native_id is not None:
        out["sensor_reader"] = thread.native_id
    return out


def display_threads() -> list[int]:
    """Native ids of the live panel's threads (kept at normal priority)."""
    return [t.native_id for t in threading.enumerate()
            if t.name == DISPLAY_THREAD and t.native_id is not None]


@contextmanager
def engaged(plan: RealtimePlan, orch: Any) -> Iterator[rt.Granted]:
    """Apply ``plan`` to the calling (loop) thread and its helpers for the length of a run;
    everything is undone on the way out, whatever ends the run."""
    s, g = plan.settings, rt.Granted()
    me = threading.get_native_id()
    old_affinity = os.sched_getaffinity(me)
    loop = orch.loop

    def note(c: Collection) -> None:
        orch.note("loop", "gc_collect", where=c.where, generation=c.generation,
                  duration_ms=round(c.duration_s * 1e3, 3), collected=c.collected)

    collector = TickCollector(orch.clock, loop.period_s, on_collect=note,
                              between_trials=lambda: orch.handler is None)

    def attempt(what: str, fn: Callable[[], None]) -> bool:
        try:
            fn()
            return True
        except OSError as exc:
            g.problems.append(f"{what}: {exc.strerror or exc}")
            return False

    try:
        if s.priority is not None:
            prio = s.priority
            top = min(prio + 1, rt.fifo_range()[1])
            attempt(f"loop SCHED_FIFO {prio}", functools.partial(rt.set_fifo, me, prio))
            for role, tid in reader_threads(orch).items():
                attempt(f"{role} SCHED_FIFO {top}", functools.partial(rt.set_fifo, tid, top))
                g.note_thread(role, tid)
            for tid in display_threads():
                attempt("display SCHED_OTHER", functools.partial(rt.set_normal, tid))
                g.note_thread("display", tid)
        g.note_thread("loop", me)
        if s.cpu and attempt(f"cpu {list(s.cpu)}", lambda: os.sched_setaffinity(me, s.cpu)):
            g.cpu = sorted(os.sched_getaffinity(me))
        collector.start()  # setup is done: freeze it, and no automatic collection from here
        loop.idle = collector.idle
        if s.lock_memory:
            g.memory_locked = attempt("mlockall", rt.lock_memory)
        orch.update_manifest(realtime=plan.manifest(g) | {"gc_frozen": collector.frozen})
        orch.session.journal("loop", "realtime_engaged", threads=g.threads,
                             memory_locked=g.memory_locked, gc_frozen=collector.frozen,
                             problems=g.problems)
        if g.problems and not plan.optional:
            orch.fail("real-time not granted: " + "; ".join(g.problems))
        yield g
    finally:
        loop.idle = None
        collector.stop()
        if g.memory_locked:
            rt.unlock_memory()
        for action in (lambda: os.sched_setaffinity(me, old_affinity),
                       lambda: rt.set_normal(me)):
            try:
                action()
            except OSError:
                pass
        orch.session.journal("loop", "realtime_released", gc_collections=collector.count,
                             gc_total_ms=round(collector.total_s * 1e3, 3),
                             gc_max_ms=round(collector.max_s * 1e3, 3))
