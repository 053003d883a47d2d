"""Statistical fidelity of the simulated population: many seeded studies against the thesis.

Each study is the thesis's: 15 participants do the user study and the delay preference, the
first 8 the step and pseudorandom trials too (``protocols/full_study.yaml``), simulated on
the fast path and analysed by ``handshake analyze``'s code. The bench reports, for each band
of the thesis's figures, how often a study falls in it, and for each effect the thesis
reports, how often the same test finds it (targets: bands >= 80 %, effects >= 70 %, Q4 with
no significant pair >= 80 %). Studies run in parallel over the cores. Baseline measured in
the same run: one participant's session of the protocol as a full dry run against the fast
path, which must stay at least 10x faster.

    PYTHONPATH=. python bench/population.py                 # 20 studies of 15, all cores
    PYTHONPATH=. python bench/population.py --studies 4 -j 2 --seed 100
    PYTHONPATH=. python bench/population.py --protocol protocols/user_study.yaml --draws independent
    PYTHONPATH=. python bench/population.py --against main --no-baseline --studies 0

``--against REV`` also measures, in pairs, ``study power``'s small workload (3 studies of 15,
one worker) under REV's code and this checkout's, interleaved on the same load, and prints the
old/new ratio (bench/_paired.py); the two must give the same power figures.

A protocol without some phases (user_study.yaml has no step, pseudorandom or delay trials)
leaves their bands unjudged.
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import _paired
from _fast_vs_dry import TARGET_RATIO, describe, fast_vs_dry

from orchestrator.protocol import load_protocol
from orchestrator.simulation import bands
from orchestrator.simulation.fast_study import StudyDesign, analyse, simulate

ROOT = Path(__file__).resolve().parents[1]

BAND_TARGET, EFFECT_TARGET, NULL_TARGET = 0.8, 0.7, 0.8


def one_study(args: tuple[str, int, int, int, int | None, str | None, str]) -> dict:
    """Simulate and analyse one study; its figures, band hits and effects found."""
    protocol_path, seed, n, open_loop, repeats, population_path, draws = args
    from orchestrator.simulation import population

    pop = population.load(population_path) if population_path else None
    t0 = time.perf_counter()
    design = StudyDesign(n, open_loop, open_loop_repeats=repeats)
    runs = simulate(load_protocol(protocol_path), design, seed, pop, draws=draws)
    res = analyse(runs)
    figs = bands.figures(res)
    return {"seed": seed, "figures": figs, "hits": bands.check(figs),
            "effects": bands.effects(res, [*bands.THESIS_EFFECTS, *bands.NULL_EFFECTS]),
            "seconds": time.perf_counter() - t0}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--studies", type=int, default=20)
    ap.add_argument("--participants", type=int, default=15)
    ap.add_argument("--open-loop", type=int, default=8, help="participants doing step and "
                    "pseudorandom trials (the thesis: 8)")
    ap.add_argument("--repeats", type=int, default=None, help="at most this many repetitions "
                    "of each step and pseudorandom trial (default: the protocol's 5, the "
                    "thesis's; 2 halves the bench's time)")
    ap.add_argument("--seed", type=int, default=1, help="first study seed")
    ap.add_argument("-j", "--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--protocol", default=str(ROOT / "protocols" / "full_study.yaml"))
    ap.add_argument("--population", default=None, help="population file (default: shipped)")
    ap.add_argument("--draws", choices=("stratified", "independent"), default="stratified",
                    help="participants balanced over their numbers, as in dry runs (default), "
                    "or drawn independently, as in `handshake study power`")
    ap.add_argument("--no-baseline", action="store_true", help="skip the dry run against the "
                    "fast path")
    ap.add_argument("--against", metavar="REV", default=None, help="also time study power's "
                    "small workload under git revision REV and this checkout, in pairs")
    ap.add_argument("--new", metavar="REV", default=None, help="with --against: time git "
                    "revision REV as the new code instead of this checkout as it is")
    ap.add_argument("--rounds", type=int, default=3, help="pairs for --against (default 3)")
    args = ap.parse_args(argv)
    ratio_ok = True
    if args.against is not None:
        pair = _paired.paired(args.against, new=args.new, rounds=args.rounds)
        print(_paired.describe(args.against, pair, 3, 15, args.new) + "\n")
    if not args.no_baseline:
        full, fast = fast_vs_dry(Path(args.protocol), seed=args.seed)
        ratio_ok = full / fast >= TARGET_RATIO
        print(describe(f"one participant's {Path(args.protocol).name}", full, fast) + "\n")
    if args.studies < 1:  # only the timings
        return 0 if ratio_ok else 1

    jobs = [(args.protocol, args.seed + i, args.participants, args.open_loop, args.repeats,
             args.population, args.draws)
            for i in range(args.studies)]
    t0 = time.perf_counter()
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            results = list(pool.map(one_study, jobs))
    else:
        results = [one_study(j) for j in jobs]
    wall = time.perf_counter() - t0
    serial = sum(r["seconds"] for r in results)
    n = len(results)
    print(f"{n} studies x {args.participants} participants, {args.draws} draws (seeds {args.seed}.."
          f"{args.seed + n - 1}), {args.jobs} workers: {wall:.1f} s wall, {serial:.1f} s of "
          f"study time (x{serial / wall:.2f} over one worker)\n")
    print(f"{'band':58s} {'thesis':>16s} {'median':>8s} {'min':>8s} {'max':>8s} {'hit':>6s}")
    ok = True
    for b in bands.BANDS:
        vals = [r["figures"].get(b.name) for r in results]
        vals = [v for v in vals if v is not None]
        hits = [r["hits"].get(b.name, False) for r in results]
        rate = sum(hits) / n
        if vals:
            ok &= rate >= BAND_TARGET
            vals.sort()
            med, lo, hi = vals[len(vals) // 2], vals[0], vals[-1]
            print(f"{b.name:58s} {b.describe():>16s} {med:8.2f} {lo:8.2f} {hi:8.2f} "
                  f"{100 * rate:5.0f}%{'' if rate >= BAND_TARGET else ' <'}")
        else:
            print(f"{b.name:58s} {b.describe():>16s} {'(none)':>8s}")
    print(f"\n{'effect (thesis alpha 0.05; Bonferroni on questions)':58s} {'found':>8s}")
    for e in [*bands.THESIS_EFFECTS, *bands.NULL_EFFECTS]:
        rate = sum(r["effects"][e] for r in results) / n
        target = NULL_TARGET if e in bands.NULL_EFFECTS else EFFECT_TARGET
        ok &= rate >= target
        label = "Q4: no significant pair" if e in bands.NULL_EFFECTS else e
        print(f"{label:58s} {100 * rate:7.0f}%{'' if rate >= target else ' <'}")
    ok &= ratio_ok
    print(f"\nall targets met: {'yes' if ok else 'NO'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
