"""``handshake study power``'s options, and their typed form (``simulation.power.PowerOptions``)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from orchestrator.commands.options import int_between
from orchestrator.core.exit_codes import ExitCode
from orchestrator.simulation import power
from orchestrator.spec.bounds import MAX_JOBS, MAX_PARTICIPANTS


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the power options."""
    parser.description = (
        "Probability of detecting each effect against the number of participants, from "
        "studies simulated with the population model (protocols/simulation/population.yaml). "
        "Example: handshake study power protocols/user_study.yaml --participants 8,10,15,20 "
        "--studies 100 --effect Q1:C2-C4 --effect F_h:C2-C3")
    parser.add_argument("protocol", type=Path, help="a protocol with a user_study phase")
    parser.add_argument("--participants", default=power.DEFAULT_SIZES, metavar="N,N,...",
                        help=f"study sizes, each 2 to {MAX_PARTICIPANTS} (default "
                        f"{power.DEFAULT_SIZES})")
    parser.add_argument("--studies", type=int, default=100,
                        help="simulated studies per size (default 100)")
    parser.add_argument("-j", "--jobs", type=int_between(1, MAX_JOBS),
                        default=os.cpu_count() or 1,
                        help=f"worker processes, 1 to {MAX_JOBS} (default: every core)")
    parser.add_argument("--effect", action="append", default=[], metavar="MEASURE:A-B",
                        help="an effect of interest, e.g. Q1:C2-C4 or F_h:C2-C3 (repeatable; "
                        "default: the thesis's effects and Q4:none)")
    parser.add_argument("--alpha", type=float, default=power.bands.ALPHA,
                        help="significance level (default 0.05, the thesis's)")
    parser.add_argument("--seed", type=int, default=1, help="first study seed (default 1)")
    parser.add_argument("--population", type=Path, default=None,
                        help="population parameters (default protocols/simulation/"
                        "population.yaml)")
    parser.add_argument("--draws", default="independent", metavar="independent|stratified",
                        help="how each study's participants are drawn: independently, as a "
                        "real recruitment (default), or balanced over their numbers as in dry "
                        "runs (hides the variance between studies)")
    parser.add_argument("--out", type=Path, default=None,
                        help="folder for power.csv, power.json and power.png (default: none)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def options(args: argparse.Namespace) -> power.PowerOptions:
    """The parsed options, typed."""
    return power.PowerOptions(
        protocol=args.protocol, participants=args.participants, studies=args.studies,
        jobs=args.jobs, effect=tuple(args.effect), alpha=args.alpha, seed=args.seed,
        population=args.population, draws=args.draws, out=args.out, json=args.json,
        quiet=args.quiet)


def run(args: argparse.Namespace) -> ExitCode:
    """Estimate the power the options ask for."""
    return power.run(options(args))
