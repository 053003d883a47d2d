"""How long ``handshake study power`` takes: 100 studies of 15 participants on 2 cores must take
at most 434 s (the figure before the fast path ran the kinds' own handlers). Baseline measured
in the same run: one participant's user study as a full dry run (emulated devices, state
machine, session files) against the fast path, which must stay at least 10x faster.

    PYTHONPATH=. python bench/power.py                  # 100 studies x 15, 2 workers
    PYTHONPATH=. python bench/power.py --studies 10     # a quick look
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from _fast_vs_dry import TARGET_RATIO, describe, fast_vs_dry

from orchestrator.cli import main as cli

ROOT = Path(__file__).resolve().parents[1]

STUDY = ROOT / "protocols" / "user_study.yaml"
TARGET_S = 434.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--studies", type=int, default=100)
    ap.add_argument("--participants", type=int, default=15)
    ap.add_argument("-j", "--jobs", type=int, default=2)
    args = ap.parse_args(argv)

    full, fast = fast_vs_dry(STUDY)
    print(describe("one participant's user study", full, fast))

    t0 = time.perf_counter()
    code = cli(["study", "power", str(STUDY), "--participants", str(args.participants), "--studies",
                str(args.studies), "-j", str(args.jobs), "--quiet"])
    wall = time.perf_counter() - t0
    scaled = wall * 100 / args.studies * args.participants / 15
    print(f"power: {args.studies} studies x {args.participants} participants on {args.jobs} "
          f"workers: {wall:.1f} s (100 x 15 scaled: {scaled:.0f} s; target {TARGET_S:.0f} s: "
          f"{'met' if scaled <= TARGET_S else 'MISSED'}); as full dry runs it would take about "
          f"{full * args.studies * args.participants / args.jobs:.0f} s")
    return code or int(scaled > TARGET_S or full / fast < TARGET_RATIO)


if __name__ == "__main__":
    raise SystemExit(main())
