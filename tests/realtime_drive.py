"""A wall-clock dry run with every thread of a real run: the loop (this thread), the threaded
sensor reader, the key reader on a pty and the live panel, under
``orchestrator.run.realtime_request``."""

from __future__ import annotations

import io
import os
import pty
from pathlib import Path
from typing import Any

import pytest
from rich.console import Console

from orchestrator.control import realtime as rt
from orchestrator.control.clock import MonotonicClock
from orchestrator.operator.inputs import OperatorInput
from orchestrator.operator.snapshot import SnapshotBox
from orchestrator.run.launch import execute, prepare_new
from orchestrator.run.realtime_request import RealtimeRequest, plan_for, wrap_around
from orchestrator.run.rig import operator_terminal
from orchestrator.simulation.operator import SimulatedOperator
from orchestrator.simulation.rig import build_sim_rig

PRIO = 80


def skip_without_fifo(prio: int = PRIO) -> None:
    """Skip where the OS forbids SCHED_FIFO (the reason says which limit)."""
    why = rt.probe_fifo(prio)
    if why:
        pytest.skip(f"this OS forbids real-time scheduling here: {why}")


def step_protocol(tmp: Path, hold_s: float, levels: int = 2, repeats: int = 1) -> Path:
    """A step protocol at 1 kHz of ``repeats`` trials, ``levels`` levels of ``hold_s``."""
    lv = ", ".join(str(4000 + 2000 * i) for i in range(levels))
    path = tmp / "rt_step.yaml"
    path.write_text(
        "name: rt-step\n"
        "hardware:\n  hand: {url: \"qbsim://rig\"}\n"
        "  sensors: {url: \"fsrsim://rig\", rate_hz: 200}\n"
        "rate_hz: 1000\n"
        f"phases:\n  - {{kind: step, levels: [{lv}], hold_s: {hold_s}, repeats: {repeats}, "
        "rest_s: 0.2}\n")
    return path


class Watcher(SimulatedOperator):
    """The simulated operator, plus ``probe(orch, rec)`` called on every tick (loop thread)."""

    def __init__(self, participant: Any, probe: Any) -> None:
        super().__init__(participant)
        self.probe = probe

    def on_tick(self, orch: Any, rec: Any) -> None:
        self.probe(orch, rec)
        super().on_tick(orch, rec)


def realtime_dry_run(tmp: Path, protocol: Path, probe: Any, *, prio: int = PRIO,
                     lock_memory: bool = False) -> Any:
    """Run ``protocol`` at wall-clock speed with ``--rt prio``; ``probe`` sees every tick."""
    clock = MonotonicClock()
    request = RealtimeRequest(rt=prio, lock_memory=lock_memory)
    prepared = prepare_new(protocol, "rt01", tmp / "sessions", clock, mode="dry-run")
    from orchestrator.run.launch import load_checked_protocol

    plan = plan_for(request, load_checked_protocol(protocol))
    plan.record(prepared.session)
    rig = build_sim_rig(prepared, clock)
    inputs, box = OperatorInput(), SnapshotBox()
    master, slave = pty.openpty()
    console = Console(file=io.StringIO(), force_terminal=True, width=100, height=30)

    def around(orch: Any) -> Any:
        return operator_terminal(inputs, box, keys=True, protocol=orch.protocol,
                                 console=console, stream=slave)

    try:
        return execute(prepared, clock=clock, hand=rig.hand, board=rig.board,
                       sessions_root=tmp / "sessions", inputs=inputs, box=box,
                       agent=Watcher(rig.participant, probe),
                       around=wrap_around(plan, around))
    finally:
        from hardware.sim import registry

        registry.unregister(rig.name)
        os.close(master)
        os.close(slave)
