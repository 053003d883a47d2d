"""Benchmark a hand kind's ``open()`` called from another thread while a loop thread talks to
the hand, against a bare 10-byte pty write from another thread under the same contention
(the least any ``open()`` can do), in one run; then how long the conformance kit takes.

    python bench/device_open.py                  # softhand, 5 rounds of 200 calls each
    python bench/device_open.py --kind NAME      # an installed plug-in hand
    python bench/device_open.py --load 2         # with 2 CPU hogs
    python bench/device_open.py --no-kit         # the latency only

The hand runs on its own-process emulator (``Emulator.command``) on a pty; the interpreter's
switch interval is the one a run sets. Rounds alternate device and baseline, so a change in
the machine's load hits both. Target (the kit's ``open_from_thread``): 90 % of calls within
1 ms; printed: p50/p90/p99/max of each and the device/baseline ratios.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _load import add_load_argument, cpu_load  # noqa: E402

from hardware.clock import MonotonicClock  # noqa: E402
from orchestrator.api import _kit_open  # noqa: E402
from orchestrator.api._kit_ports import OwnProcessEmulator  # noqa: E402
from orchestrator.api.testing import ServedLimits, check_hand, check_sensor  # noqa: E402
from orchestrator.devices import device_registry  # noqa: E402


def quantiles(values: list[float]) -> dict[str, float]:
    ranked = sorted(values)
    at = lambda q: ranked[max(0, int(q * len(ranked)) - 1)]  # noqa: E731
    return {"p50": statistics.median(ranked), "p90": at(0.9), "p99": at(0.99),
            "max": ranked[-1]}


def line(name: str, q: dict[str, float]) -> str:
    return f"  {name:<34}" + "".join(f"{k} {v * 1e3:7.3f} ms  " for k, v in q.items())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kind", default="softhand", help="hand kind (default softhand)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--calls", type=int, default=200, help="calls per round")
    parser.add_argument("--no-kit", action="store_true", help="skip timing the kit")
    add_load_argument(parser)
    args = parser.parse_args()
    kind = device_registry().hand(args.kind)
    _kit_open.CALLS = args.calls
    device: list[float] = []
    baseline: list[float] = []
    with cpu_load(args.load):
        emu = OwnProcessEmulator(kind.emulator.command)
        hand = kind.open(emu.path, MonotonicClock(), {})
        hand.connect()
        hand.activate()
        lim = hand.limits
        q = lim.q_min + (lim.q_max - lim.q_min) // 3
        slice_was = sys.getswitchinterval()
        sys.setswitchinterval(_kit_open.RUN_GIL_SLICE_S)

        def fail(check: str, message: str) -> AssertionError:
            return AssertionError(f"{check}: {message}")

        try:
            for _ in range(args.rounds):
                device += _kit_open._while_looping(hand, q, fail)
                baseline += _kit_open.bare_write_latencies(args.calls)
        finally:
            sys.setswitchinterval(slice_was)
            hand.close()
            emu.kill()
    d, b = quantiles(device), quantiles(baseline)
    print(f"open() from another thread while a loop talks to '{args.kind}' "
          f"({len(device)} calls, load {args.load}):")
    print(line(f"{args.kind}.open()", d))
    print(line("baseline: bare 10-byte pty write", b))
    print("  ratio device/baseline: " + "  ".join(f"{k} {d[k] / b[k]:.2f}x" for k in d))
    verdict = "met" if d["p90"] <= _kit_open.OPEN_BOUND_S else "NOT met"
    print(f"  target 90 % within {_kit_open.OPEN_BOUND_S * 1e3:g} ms: {verdict}; "
          f"calls over 1 ms: {sum(t > 0.001 for t in device)} device, "
          f"{sum(t > 0.001 for t in baseline)} baseline")
    if not args.no_kit:
        reg = device_registry()
        t0 = time.perf_counter()
        check_hand(reg.hand("softhand"), {}, limits=ServedLimits(("--q-max", "12000"), 0,
                                                                 12000))
        t1 = time.perf_counter()
        check_sensor(reg.sensor("fsr_board"), {})
        t2 = time.perf_counter()
        print(f"conformance kit, every check: softhand {t1 - t0:.1f} s, fsr_board "
              f"{t2 - t1:.1f} s")
    return 0 if d["p90"] <= _kit_open.OPEN_BOUND_S else 1


if __name__ == "__main__":
    sys.exit(main())
