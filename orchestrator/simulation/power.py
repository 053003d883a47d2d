"""``handshake study power PROTOCOL``: how likely a study of N participants is to find each effect,
under the simulated population.

For each study size it simulates ``--studies`` studies (seeds ``--seed``, ``--seed`` + 1, ...,
the same seeds for every size) of the protocol's user study on the fast path, analyses each
with ``handshake analyze``'s code and counts how often each effect is found: an F_h pair by
the analysis's t-test at ``--alpha``, a question pair by the pairwise t-tests with Bonferroni
correction (the thesis's tests, 6.1). Writes ``power.csv``, ``power.json`` and ``power.png``.
Participants are drawn independently by default (``--draws``), as a real recruitment samples
them: the stratified draws of dry runs make studies more alike than real ones (see
docs/simulation.md for what that changes).
"""

from __future__ import annotations

import contextlib
import functools
import gc
import json
import multiprocessing
import os
import signal
import sys
import tempfile
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from orchestrator.core.exit_codes import ExitCode
from orchestrator.simulation import bands, guard
from orchestrator.spec.bounds import MAX_PARTICIPANTS

DEFAULT_SIZES = "8,10,15,20"
PROG = "handshake study power"


@dataclass(frozen=True)
class PowerOptions:
    """What ``handshake study power`` is asked (its options are in
    orchestrator/commands/study_power.py)."""

    protocol: Path
    participants: str = DEFAULT_SIZES
    studies: int = 100
    jobs: int = 1
    effect: tuple[str, ...] = ()
    alpha: float = bands.ALPHA
    seed: int = 1
    population: Path | None = None
    draws: str = "independent"
    out: Path | None = None
    json: bool = False
    quiet: bool = False


def _fail(message: str) -> ExitCode:
    print(f"{PROG}: {message}", file=sys.stderr)
    return ExitCode.BAD_INPUT


@functools.lru_cache(maxsize=4)
def _protocol(path: str) -> Any:
    from orchestrator.protocol import load_protocol

    return load_protocol(path)


@functools.cache
def _settle() -> None:
    """Once per process, after the imports and the protocol: move what lives for the whole
    process (modules, scipy's tables, the protocol) out of the garbage collector's sight. The
    analysis's Holm correction (statsmodels' ``multipletests``) calls ``gc.collect()`` each
    time, which otherwise walks every object of scipy and statsmodels: about a tenth of a
    simulated study's time. Nothing is freed or kept differently, so the figures are the same.
    """
    gc.freeze()


def study_effects(job: tuple[str, int, int, tuple[str, ...], float, str | None, str]) -> dict:
    """One simulated study (worker): which effects it finds."""
    from orchestrator.simulation import population
    from orchestrator.simulation.fast_study import StudyDesign, analyse, simulate

    protocol_path, n, seed, effects, alpha, population_path, draws = job
    protocol = _protocol(protocol_path)
    _settle()
    pop = population.load(population_path) if population_path else None
    pairs = bands.force_pairs(list(effects))
    forced = frozenset(c for pair in pairs for c in pair)
    study = frozenset(protocol.plugins.kinds("handshakes"))  # the user study's trials
    design = StudyDesign(n, 0, phases=study, force_controllers=forced)
    res = analyse(simulate(protocol, design, seed, pop, draws=draws), compare=pairs)
    return {"n": n, "seed": seed, "found": bands.effects(res, list(effects), alpha)}


def _validate(args: PowerOptions) -> tuple[PowerOptions, list[int], list[str]] | str:
    from orchestrator.protocol import ProtocolError

    try:
        sizes = sorted({int(x) for x in str(args.participants).split(",") if x.strip()})
    except ValueError:
        return f"--participants {args.participants!r}: expected numbers like 8,10,15,20"
    if not sizes or min(sizes) < 2 or max(sizes) > MAX_PARTICIPANTS:
        return (f"--participants {args.participants!r}: each size must be 2 to "
                f"{MAX_PARTICIPANTS}")
    if args.studies < 1:
        return f"--studies {args.studies}: must be at least 1"
    if args.draws not in ("independent", "stratified"):
        return f"--draws {args.draws!r}: expected independent or stratified"
    if not 0 < args.alpha < 1:
        return f"--alpha {args.alpha}: must be between 0 and 1"
    from orchestrator import shipped

    # a shipped protocol's name works too
    args = replace(args, protocol=Path(shipped.resolve(args.protocol)))
    if not args.protocol.exists():
        return f"{args.protocol}: no such protocol file"
    try:
        protocol = _protocol(str(args.protocol))
    except ProtocolError as exc:
        return str(exc).splitlines()[0] if str(exc) else f"{args.protocol}: invalid protocol"
    # the phase whose kind declares the conditions a study counterbalances (Roles)
    study = [ph for ph in protocol.phases if protocol.plugins.counterbalanced(ph.kind)]
    if not study:
        return (f"{args.protocol}: no user_study phase to estimate power for (no phase whose "
                "kind counterbalances conditions); allowed: a protocol with one")
    effects = list(args.effect) or [*bands.THESIS_EFFECTS, *bands.NULL_EFFECTS]
    known = set(study[0].controllers)
    asked = protocol.plugins.has_questionnaire(study[0].kind)
    questions = {q.id for q in study[0].questions} if asked else set()
    for e in effects:
        try:
            measure, a, b = bands.parse_effect(e)
        except ValueError as exc:
            return str(exc)
        if measure != "F_h" and measure not in questions:
            return f"effect {e!r}: {measure} is not a question of the protocol " \
                   f"({', '.join(sorted(questions))})"
        for c in (a, b) if a != "none" else ():
            if c not in known:
                return f"effect {e!r}: controller {c} is not in the user study " \
                       f"({', '.join(sorted(known))})"
    if args.population is not None:
        from orchestrator.simulation import population

        try:
            population.load(args.population)
        except population.PopulationError as exc:
            return str(exc)
    return args, sizes, effects


def wilson(k: int, n: int) -> tuple[float, float]:
    """95 % Wilson interval of a detection rate (scipy's binomtest)."""
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(0.95, method="wilson")
    return float(ci.low), float(ci.high)


def tabulate(results: list[dict], sizes: list[int], effects: list[str]) -> list[dict]:
    """Rows: size, effect, studies, found, power, CI."""
    rows = []
    for n in sizes:
        mine = [r for r in results if r["n"] == n]
        for e in effects:
            k = sum(r["found"][e] for r in mine)
            lo, hi = wilson(k, len(mine))
            rows.append({"participants": n, "effect": e, "studies": len(mine), "found": k,
                         "power": k / len(mine), "ci95_low": lo, "ci95_high": hi})
    return rows


def effect_label(effect: str) -> str:
    """``Q4:none`` -> "Q4: no significant pair"; any other effect as it is written."""
    return f"{effect.split(':')[0]}: no significant pair" if effect.endswith(":none") else effect


MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*")


def figure(rows: list[dict], effects: list[str]) -> Any:
    """Power against N, one line per effect with 95 % intervals, each with its own marker and
    a small sideways offset so that equal powers do not hide each other; the participant axis
    has the simulated sizes as its ticks. ``Qn:none`` (no pair found: what the thesis found
    for Q4) is not a power: it is drawn in a panel of its own below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    powers = [e for e in effects if not e.endswith(":none")]
    nulls = [e for e in effects if e.endswith(":none")]
    sizes = sorted({r["participants"] for r in rows})
    gap = min((b - a for a, b in zip(sizes, sizes[1:], strict=False)), default=1)
    if nulls:
        fig, (ax, ax_null) = plt.subplots(2, 1, figsize=(7, 6.2), sharex=True,
                                          gridspec_kw={"height_ratios": [3, 1.3]})
        groups = [(ax, powers), (ax_null, nulls)]
    else:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        groups = [(ax, powers)]
    for axis, mine in groups:
        for i, e in enumerate(mine):
            rs = sorted((r for r in rows if r["effect"] == e), key=lambda r: r["participants"])
            shift = (i - (len(mine) - 1) / 2) * gap * 0.24 / max(1, len(mine) - 1)
            ns = [r["participants"] + shift for r in rs]
            pw = [r["power"] for r in rs]
            err = [[r["power"] - r["ci95_low"] for r in rs],
                   [r["ci95_high"] - r["power"] for r in rs]]
            axis.errorbar(ns, pw, yerr=err, marker=MARKERS[i % len(MARKERS)], capsize=3,
                          ms=5, lw=1.2, alpha=0.9, label=effect_label(e))
        axis.set_ylim(0, 1.02)
        axis.set_xticks(sizes)
        axis.legend(fontsize=8, loc="lower right")
    ax.axhline(0.8, color="grey", lw=0.8, ls="--")
    ax.set_ylabel("probability of finding the effect")
    ax.set_title("Study power under the simulated population")
    bottom = groups[-1][0]
    if nulls:
        bottom.set_ylabel("share of studies\nfinding no pair")
        bottom.set_title("Not a power: how often no pair of the question is significant",
                         fontsize=9)
    bottom.set_xlabel("participants")
    fig.tight_layout()
    return fig


def plot(rows: list[dict], effects: list[str], path: Path) -> Path:
    """:func:`figure`, written to ``path``."""
    import matplotlib.pyplot as plt

    fig = figure(rows, effects)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _print_table(rows: list[dict], sizes: list[int], effects: list[str], seconds: float,
                 studies: int) -> None:
    from rich.table import Table

    from orchestrator.operator.table_console import table_console

    table = Table(title=f"Power: {studies} simulated studies per size ({seconds:.0f} s)")
    table.add_column("effect")
    for n in sizes:
        table.add_column(f"N = {n}", justify="right")
    for e in effects:
        cells = []
        for n in sizes:
            r = next(r for r in rows if r["participants"] == n and r["effect"] == e)
            cells.append(f"{100 * r['power']:.0f} % ({100 * r['ci95_low']:.0f}-"
                         f"{100 * r['ci95_high']:.0f})")
        table.add_row(effect_label(e), *cells)
    table_console().print(table)


def run(args: PowerOptions) -> ExitCode:
    """Simulate, count, report."""
    checked = _validate(args)
    if isinstance(checked, str):
        return _fail(checked)
    args, sizes, effects = checked
    pop = str(args.population) if args.population else None
    jobs = [(str(args.protocol), n, args.seed + i, tuple(effects), float(args.alpha), pop,
             args.draws) for n in sizes for i in range(args.studies)]
    t0 = time.perf_counter()
    results: list[dict] = []
    try:
        with _sigterm_interrupts():
            results = _run_jobs(jobs, max(1, int(args.jobs)), quiet=args.quiet or args.json)
    except KeyboardInterrupt as exc:
        print(f"handshake study power: interrupted ({str(exc) or 'Ctrl-C'})", file=sys.stderr)
        return ExitCode.INTERRUPTED
    except guard.PluginFault as exc:  # one line: the plug-in, its hook, file:line
        print(f"{PROG}: {exc}", file=sys.stderr)
        return ExitCode.FAILED
    seconds = time.perf_counter() - t0
    rows = tabulate(results, sizes, effects)
    out = {"protocol": str(args.protocol), "studies": args.studies, "alpha": args.alpha,
           "seed": args.seed, "draws": args.draws, "participants": sizes, "effects": effects,
           "seconds": seconds, "rows": rows}
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "power.json").write_text(json.dumps(out, indent=1), encoding="utf-8")
        import csv

        with (args.out / "power.csv").open("w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        out["figure"] = str(plot(rows, effects, args.out / "power.png"))
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        _print_table(rows, sizes, effects, seconds, args.studies)
        if args.out is not None:
            print(f"wrote {args.out / 'power.csv'}, power.json and power.png")
    return ExitCode.OK


def _run_jobs(jobs: list[tuple], workers: int, quiet: bool) -> list[dict]:
    """Run the studies over ``workers`` processes, with a progress bar unless ``quiet``. A
    fault in plug-in code is a PluginFault here, whichever process met it; on any way out the
    workers are ended at once (Ctrl-C does not wait for the studies they are in)."""
    from rich.progress import Progress

    results: list[dict] = []
    with Progress(disable=quiet, transient=True) as progress:
        task = progress.add_task("simulated studies", total=len(jobs))
        if workers == 1:
            guard.on_stuck = functools.partial(_stuck, None)
            for job in jobs:
                results.append(study_effects(job))
                progress.advance(task)
            return results
        import orchestrator.simulation.fast_study  # noqa: F401 - the workers fork with it loaded

        with tempfile.TemporaryDirectory(prefix="handshake-power-") as tmp:
            fault = Path(tmp) / "fault.txt"
            pool = ProcessPoolExecutor(workers, initializer=_worker, initargs=(str(fault),))
            try:
                for r in pool.map(study_effects, jobs, chunksize=max(1, len(jobs) // (
                        workers * 20))):
                    results.append(r)
                    progress.advance(task)
            except BrokenProcessPool:
                text = fault.read_text(encoding="utf-8") if fault.exists() else ""
                raise guard.PluginFault(text.strip() or "a worker process ended without "
                                        "saying why (killed, or out of memory?)") from None
            finally:
                _end(pool)
    return results


def _worker(fault: str) -> None:
    """A worker's start: Ctrl-C is the parent's to handle (it ends the workers), SIGTERM (the
    parent's way to end it) ends it silently, and a call stuck in plug-in code hands its one
    line to the parent through ``fault``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the parent's handler came with the fork
    guard.on_stuck = functools.partial(_stuck, fault)


def _stuck(fault: str | None, line: str) -> None:
    """End this process, stuck in plug-in code: the one line to the parent, or printed."""
    if fault is None:
        print(f"{PROG}: {line}", file=sys.stderr, flush=True)
    else:
        Path(fault).write_text(line + "\n", encoding="utf-8")
    os._exit(ExitCode.FAILED)


def _end(pool: ProcessPoolExecutor) -> None:
    """Stop the pool now: its workers are killed, not waited for (each may be in a study)."""
    for child in multiprocessing.active_children():
        child.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def _sigterm_interrupts() -> Iterator[None]:
    """SIGTERM ends the studies as Ctrl-C does (one line, the workers ended)."""
    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt("SIGTERM")

    try:
        before = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread: leave SIGTERM as it is
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, before)
