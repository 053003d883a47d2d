"""How fast the operator terminal reacts: x press -> emergency handler, and one panel frame.

    python bench/operator_terminal.py [--presses 200] [--frames 200]

Baselines measured in the same run: for x, a bare thread blocked in select() on the same kind
of pty (the floor the OS sets); for the panel, rendering a plain 21-line Text of the same size.
"""

from __future__ import annotations

import argparse
import io
import os
import select
import statistics
import threading
import time
import tty

from rich.console import Console
from rich.text import Text

from orchestrator.operator.display import render, sample_snapshot
from orchestrator.operator.inputs import OperatorInput
from orchestrator.operator.keys import KeyReader


def _pct(values: list[float], q: float) -> float:
    return sorted(values)[min(len(values) - 1, int(q * len(values)))]


def _time_presses(
    master: int, presses: int, got: threading.Event, stamps: list[float]
) -> list[float]:
    """Write ``x`` ``presses`` times; seconds from each write to the stamp it caused."""
    out = []
    for _ in range(presses):
        got.clear()
        t0 = time.perf_counter()
        os.write(master, b"x")
        got.wait(1)
        out.append(stamps[-1] - t0)
        time.sleep(0.002)
    return out


def bare_pty_latency(presses: int) -> list[float]:
    """A thread in select() reading one byte: write -> read, seconds."""
    master, slave = os.openpty()
    tty.setcbreak(slave)  # same terminal mode as KeyReader, so only the code differs
    got = threading.Event()
    stamps: list[float] = []
    stop = False

    def reader() -> None:
        while not stop:
            ready, _, _ = select.select([slave], [], [], 0.05)
            if ready and os.read(slave, 64):
                stamps.append(time.perf_counter())
                got.set()

    th = threading.Thread(target=reader, daemon=True)
    th.start()
    out = _time_presses(master, presses, got, stamps)
    stop = True
    th.join(1)
    os.close(master)
    os.close(slave)
    return out


def keyreader_latency(presses: int) -> list[float]:
    """KeyReader in cbreak mode on a pty: write 'x' -> emergency handler called, seconds."""
    master, slave = os.openpty()
    inputs = OperatorInput()
    got = threading.Event()
    stamps: list[float] = []
    inputs.on_emergency(lambda reason, source: (stamps.append(time.perf_counter()), got.set()))
    with KeyReader(inputs, stream=slave):
        out = _time_presses(master, presses, got, stamps)
    os.close(master)
    os.close(slave)
    return out


def frame_times(frames: int, renderable_for) -> list[float]:
    console = Console(file=io.StringIO(), force_terminal=True, width=80, height=24)
    out = []
    for _ in range(frames):
        t0 = time.perf_counter()
        console.print(renderable_for())
        out.append(time.perf_counter() - t0)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presses", type=int, default=200)
    parser.add_argument("--frames", type=int, default=200)
    args = parser.parse_args()

    bare = bare_pty_latency(args.presses)
    ours = keyreader_latency(args.presses)
    print(f"x -> handler  KeyReader  median {statistics.median(ours) * 1e3:.3f} ms"
          f"  p99 {_pct(ours, 0.99) * 1e3:.3f} ms  max {max(ours) * 1e3:.3f} ms")
    print(f"x -> read     bare pty   median {statistics.median(bare) * 1e3:.3f} ms"
          f"  p99 {_pct(bare, 0.99) * 1e3:.3f} ms")
    ratio = statistics.median(ours) / statistics.median(bare)
    print(f"ratio KeyReader / bare pty (median): {ratio:.2f}"
          f"; budget 20 ms / KeyReader p99: {0.02 / _pct(ours, 0.99):.0f}x")

    snap = sample_snapshot()
    panel = frame_times(args.frames, lambda: render(snap))
    plain = "\n".join("x" * 78 for _ in range(21))
    base = frame_times(args.frames, lambda: Text(plain))
    print(f"panel frame   render+print median {statistics.median(panel) * 1e3:.2f} ms"
          f"  p99 {_pct(panel, 0.99) * 1e3:.2f} ms")
    print(f"plain Text    print        median {statistics.median(base) * 1e3:.2f} ms")
    ratio = statistics.median(panel) / statistics.median(base)
    print(f"ratio panel / plain Text (median): {ratio:.1f}"
          f"; share of the 100 ms refresh period: {statistics.median(panel) / 0.1:.1%}")


if __name__ == "__main__":
    main()
