"""Does the operator's display cost the control loop anything? Late ticks and rows per second
of a realtime step trial with no display (the baseline), the live panel, and a frozen panel.

    python bench/frozen_display.py [--repeats 2]

The whole dry-run stack runs in process on the wall clock: production drivers, emulated
devices, the orchestrator, and ``rig.operator_terminal`` writing to a pty that a thread drains
(as a terminal emulator would). Ratios are against the no-display baseline of the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import threading
from pathlib import Path

from rich.console import Console

from orchestrator.control.clock import MonotonicClock
from orchestrator.operator.display import render
from orchestrator.operator.inputs import OperatorInput
from orchestrator.operator.snapshot import SnapshotBox
from orchestrator.run.launch import execute, prepare_new
from orchestrator.run.rig import operator_terminal, run_checklist
from orchestrator.simulation.operator import SimulatedOperator
from orchestrator.simulation.rig import build_sim_rig

PROTOCOL = """\
name: bench_display
phases:
  - {kind: step, levels: [8000, 15000], hold_s: 1.5, repeats: 1, rest_s: 0.3}
"""


def frozen_renderer(release: threading.Event):
    """Draws one frame, then blocks until released."""
    calls = [0]

    def renderer(snapshot):
        calls[0] += 1
        if calls[0] > 1:
            release.wait()
        return render(snapshot)

    return renderer


def one_run(display: str) -> tuple[int, int, float]:
    """(ticks, late ticks, rows per second) of one trial with ``display`` none|live|frozen."""
    tmp = Path(tempfile.mkdtemp(prefix="bench-display-"))
    (tmp / "p.yaml").write_text(PROTOCOL)
    clock = MonotonicClock()
    prepared = prepare_new(tmp / "p.yaml", "sim01", tmp / "s", clock, mode="dry-run")
    run_checklist(prepared.session, skip=True, skip_reason="bench")
    rig = build_sim_rig(prepared, clock)
    master, slave = os.openpty()
    stop, release = threading.Event(), threading.Event()

    def drain() -> None:
        while not stop.is_set():
            try:
                os.read(master, 65536)
            except OSError:
                return

    threading.Thread(target=drain, daemon=True).start()
    inputs, box = OperatorInput(), SnapshotBox()
    around = None
    if display != "none":
        console = Console(file=open(slave, "w", closefd=False),  # noqa: SIM115
                          force_terminal=True, width=80, height=24)
        renderer = frozen_renderer(release) if display == "frozen" else render

        def around(orch):
            return operator_terminal(inputs, box, keys=True, protocol=orch.protocol,
                                     console=console, renderer=renderer, stream=slave)

    try:
        execute(prepared, clock=clock, hand=rig.hand, board=rig.board,
                sessions_root=tmp / "s", inputs=inputs, box=box,
                agent=SimulatedOperator(rig.participant), around=around)
    finally:
        release.set()
        stop.set()
        os.close(slave)
    lines = (prepared.session.path / "journal.jsonl").read_text().splitlines()
    ended = [json.loads(x) for x in lines if '"run_ended"' in x][-1]
    csv = (prepared.session.path / "01-step.csv").read_text().splitlines()[1:]
    times = [float(row.split(",")[5]) for row in csv]
    rate = (len(times) - 1) / (times[-1] - times[0])
    return int(ended["ticks"]), int(ended["late_ticks"]), rate


def main() -> int:
    """Run each display mode ``--repeats`` times, interleaved; print totals and ratios."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    totals = {mode: [0, 0, 0.0] for mode in ("none", "live", "frozen")}
    for _ in range(args.repeats):
        for mode in totals:
            ticks, late, rate = one_run(mode)
            totals[mode][0] += ticks
            totals[mode][1] += late
            totals[mode][2] += rate / args.repeats
    base_late = totals["none"][1] / max(1, totals["none"][0])
    print(f"{'display':8s} {'ticks':>6s} {'late':>5s} {'late %':>7s} {'rows/s':>7s} "
          f"{'late vs none':>13s}")
    for mode, (ticks, late, rate) in totals.items():
        frac = late / max(1, ticks)
        ratio = frac / base_late if base_late else float("nan")
        print(f"{mode:8s} {ticks:6d} {late:5d} {100 * frac:6.1f}% {rate:7.1f} {ratio:12.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
