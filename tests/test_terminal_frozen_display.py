"""A frozen display never holds up the loop or the emergency stop.

The whole dry-run stack runs in process on the wall clock — production drivers, emulated
devices, the orchestrator, and the real operator terminal (``rig.operator_terminal``: a
``KeyReader`` on a pty and a ``LiveDisplay`` writing to it) — with a renderer that blocks
forever from its second frame on. The step trial must still log a row every 10 ms (late
ticks no more than the loaded machine causes without a display), and ``x`` written to the pty
must put the open command on the wire within 20 ms.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rich.console import Console

from orchestrator.control.clock import MonotonicClock
from orchestrator.operator.display import render
from orchestrator.operator.inputs import OperatorInput
from orchestrator.operator.snapshot import SnapshotBox
from orchestrator.run.launch import execute, prepare_new
from orchestrator.run.rig import operator_terminal, run_checklist
from orchestrator.simulation.operator import SimulatedOperator
from orchestrator.simulation.rig import build_sim_rig
from tests.terminal_drive import PTY_REALTIME, journal, last_ref_before, latency_ms

pytestmark = PTY_REALTIME

PROTOCOL = """\
name: frozen_display
phases:
  - {kind: step, levels: [8000, 15000], hold_s: 2.0, repeats: 1, rest_s: 0.3}
"""


class FreezingRenderer:
    """Draws the first frame, then blocks (as a wedged terminal write would) until released."""

    def __init__(self) -> None:
        self.calls = 0
        self.frozen = threading.Event()
        self.release = threading.Event()

    def __call__(self, snapshot):
        self.calls += 1
        if self.calls > 1:
            self.frozen.set()
            self.release.wait()
        return render(snapshot)


def wait_for(predicate, what: str, timeout_s: float = 10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def test_a_frozen_display_keeps_the_loop_at_its_rate_and_x_within_20_ms(tmp_path: Path):
    (tmp_path / "p.yaml").write_text(PROTOCOL)
    tap = tmp_path / "hand.tap"
    clock = MonotonicClock()
    prepared = prepare_new(tmp_path / "p.yaml", "sim01", tmp_path / "s", clock, mode="dry-run")
    run_checklist(prepared.session, skip=True, skip_reason="test")
    rig = build_sim_rig(prepared, clock, wiretap=str(tap))
    master, slave = os.openpty()
    console = Console(file=open(slave, "w", closefd=False), force_terminal=True,  # noqa: SIM115
                      width=80, height=24)
    renderer = FreezingRenderer()
    inputs, box = OperatorInput(), SnapshotBox()
    outcome: list = []

    def around(orch):
        return operator_terminal(inputs, box, keys=True, protocol=orch.protocol,
                                 console=console, renderer=renderer, stream=slave)

    def run() -> None:
        outcome.append(execute(prepared, clock=clock, hand=rig.hand, board=rig.board,
                               sessions_root=tmp_path / "s", inputs=inputs, box=box,
                               agent=SimulatedOperator(rig.participant), around=around))

    runner = threading.Thread(target=run, name="orchestrator")
    try:
        runner.start()
        assert renderer.frozen.wait(10), "the display never drew its second frame"
        csv = prepared.session.path / "01-step.csv"
        # poll the snapshot, not the tap file: parsing it here would hold the GIL the loop needs
        wait_for(lambda: any("hold 2/2" in p for p in box.value.state_path), "the second hold")
        time.sleep(0.5)
        assert renderer.calls == 2  # still frozen: nothing drawn since
        press = time.monotonic_ns()
        os.write(master, b"x")
        runner.join(10)
        assert not runner.is_alive()
    finally:
        renderer.release.set()
        os.close(master)
        os.close(slave)
    assert outcome[0].exit_code == 3

    lat = latency_ms(tap, press)
    print(f"\nx with the display frozen: press -> open command on the wire {lat:.2f} ms")
    assert lat <= 20.0
    assert last_ref_before(tap, press) == 15000

    rows = pd.read_csv(csv)
    t = rows["t"].to_numpy()
    span = t[-1] - t[0]
    ended = [e for e in journal(prepared.session.path) if e["event"] == "run_ended"][0]
    print(f"ticks {ended['ticks']}, late ticks {ended['late_ticks']}, rows {len(rows)} over "
          f"{span:.2f} s")
    # A loop waiting on the display would have logged nothing since the freeze (2+ s). On this
    # shared 2-core VM some ticks are late with no display at all, and the host itself stalls
    # for up to ~100 ms now and then (bench/frozen_display.py measures the no-display baseline
    # beside the frozen and the live display): the rate is judged by the median row spacing.
    assert span > 2.0
    assert len(rows) >= 0.5 * (span * 100 + 1), (len(rows), span)
    assert np.median(np.diff(t)) == pytest.approx(0.01, abs=0.0005)
    assert ended["late_ticks"] <= 0.5 * ended["ticks"]
