"""Study dry-run speed: a 10-participant user study simulated with ``-j 1``, then the same
study (a fresh copy) with ``-j 2``, in one run.

Prints the wall time of each, the speed-up of ``-j 2`` over ``-j 1`` (target: >= 1.7x on 2
cores; the baseline is the ``-j 1`` run measured here), the simulated-to-wall ratio of
each, the load average before and after (a shared machine slows the parallel run most, since
it needs both cores at once), and checks that the trial files of the two runs are
byte-identical.

    python bench/study.py [--participants 10] [--protocol protocols/user_study.yaml]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import resource
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]  # the package itself is installed (pip install -e .)

TARGET = 1.7


def digests(folder: Path) -> dict[str, str]:
    """participant/trial file -> SHA-256 over every session of a study folder."""
    return {f"{f.parent.parent.name}/{f.name}": hashlib.sha256(f.read_bytes()).hexdigest()
            for f in sorted((folder / "sessions").glob("*/*/[0-9]*.csv"))}


def one(protocol: Path, participants: int, jobs: int,
        root: Path) -> tuple[float, float, float, float]:
    """(wall seconds, simulated seconds, CPU seconds of the workers, CPU seconds of the
    busiest worker's runs) of ``study dry-run -j jobs`` on a new study."""
    from orchestrator.study.plan import create_study
    from orchestrator.study.pool import dry_run_study, remaining
    from orchestrator.study.state import participant_states

    study = create_study(root / f"j{jobs}", protocol, participants)
    todo = remaining(participant_states(study))
    c0 = _children_cpu()
    t0 = time.perf_counter()
    result = dry_run_study(study, todo, jobs)
    wall = time.perf_counter() - t0
    cpu = _children_cpu() - c0  # the pool has joined its workers: they are counted
    bad = [r for r in result.ran if r.status != "completed"] or result.errors
    if bad or len(result.ran) != participants:
        raise SystemExit(f"-j {jobs}: not every participant completed: {bad}")
    per_worker: dict[int, float] = {}
    for r in result.ran:
        per_worker[r.worker_pid] = per_worker.get(r.worker_pid, 0.0) + r.cpu_s
    return wall, result.sim_s, cpu, max(per_worker.values())


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--participants", type=int, default=10)
    parser.add_argument("--protocol", type=Path, default=ROOT / "protocols" / "user_study.yaml")
    args = parser.parse_args()
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench-study-") as tmp:
        root = Path(tmp)
        w1, s1, c1, b1 = one(args.protocol, args.participants, 1, root)
        w2, s2, c2, b2 = one(args.protocol, args.participants, 2, root)
        same = digests(root / "j1") == digests(root / "j2")
    load1 = os.getloadavg()[0]
    speedup = w1 / w2
    print(f"study dry run, {args.participants} participants of {args.protocol.name}, "
          f"{os.cpu_count()} cores, load average {load0:.2f} before, {load1:.2f} after")
    for j, w, s, c in ((1, w1, s1, c1), (2, w2, s2, c2)):
        print(f"-j {j}: {w:7.2f} s wall, {s:7.0f} s simulated, {s / w:6.0f}x real time; "
              f"workers used {c:6.1f} s CPU = {c / w:.2f} cores on average")
    print(f"speed-up -j 2 / -j 1: {speedup:.2f}x (target >= {TARGET}x on 2 idle cores); "
          f"CPU per participant {c1 / args.participants:.2f} s (-j 1), "
          f"{c2 / args.participants:.2f} s (-j 2)")
    # what the pool would give if it got every core it asked for: the speed-up is bounded by
    # the cores the machine actually granted it, which a shared host decides
    print(f"cores granted: {c1 / w1:.2f} (-j 1) vs {c2 / w2:.2f} (-j 2): the speed-up the "
          f"machine allowed was {(c2 / w2) / (c1 / w1):.2f}x")
    # load-free: the runs' own CPU time, the busiest worker's share being the critical path
    print(f"critical path (CPU of the busiest worker's runs): {b1:.1f} s (-j 1), {b2:.1f} s "
          f"(-j 2): the pool's own ceiling is {b1 / b2:.2f}x on two free cores (start-up "
          "excluded)")
    print(f"trial files identical for -j 1 and -j 2: {'yes' if same else 'NO'}")
    met = speedup >= TARGET
    print(f"verdict: speed-up {speedup:.2f}x {'meets' if met else 'MISSES'} the {TARGET}x "
          "target" + ("" if met else " (on a shared machine, see 'cores granted' above)"))
    return 0 if same and met else 1


if __name__ == "__main__":
    raise SystemExit(main())
