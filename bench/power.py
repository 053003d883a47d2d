"""How long ``handshake study power`` takes: 100 studies of 15 participants on 2 cores must take
under 10 minutes. Baseline measured in the same run: one participant's user study as a full
dry run (emulated devices, state machine, session files) against the fast path.

    PYTHONPATH=. python bench/power.py                  # 100 studies x 15, 2 workers
    PYTHONPATH=. python bench/power.py --studies 10     # a quick look
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from orchestrator.cli import main as cli
from orchestrator.population.fastsim import FastSession
from orchestrator.protocol import load_protocol
from orchestrator.simulation import population

ROOT = Path(__file__).resolve().parents[1]

STUDY = ROOT / "protocols" / "user_study.yaml"
TARGET_S = 600.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--studies", type=int, default=100)
    ap.add_argument("--participants", type=int, default=15)
    ap.add_argument("-j", "--jobs", type=int, default=2)
    args = ap.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="power-bench-") as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "orchestrator", "dry-run", str(STUDY),
                        "--participant", "P01", "--seed", "1", "--sessions", tmp, "--quiet"],
                       check=True, capture_output=True, cwd=ROOT)
        full = time.perf_counter() - t0
    t0 = time.perf_counter()
    FastSession(load_protocol(STUDY), population.draw("P01", 1), order_seed=1).run()
    fast = time.perf_counter() - t0
    print(f"one participant's user study: full dry run {full:.2f} s, fast path {fast:.2f} s "
          f"(x{full / fast:.1f} faster)")

    t0 = time.perf_counter()
    code = cli(["study", "power", str(STUDY), "--participants", str(args.participants), "--studies",
                str(args.studies), "-j", str(args.jobs), "--quiet"])
    wall = time.perf_counter() - t0
    scaled = wall * 100 / args.studies * args.participants / 15
    print(f"power: {args.studies} studies x {args.participants} participants on {args.jobs} "
          f"workers: {wall:.1f} s (100 x 15 scaled: {scaled:.0f} s; target {TARGET_S:.0f} s: "
          f"{'met' if scaled < TARGET_S else 'MISSED'}); as full dry runs it would take about "
          f"{full * args.studies * args.participants / args.jobs:.0f} s")
    return code


if __name__ == "__main__":
    raise SystemExit(main())
