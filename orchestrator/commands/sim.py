"""``handshake sim robot-vs-robot``: two simulated hands shaking with the sensorimotor delay.

Each hand runs ``F = w*F_other(t - tau) + (1 - w)*F_int``; the command prints the final
forces, the analytic equilibrium (5.10-5.12) and whether the simulation reached it.
"""

from __future__ import annotations

import argparse
import json
import sys

from orchestrator.control.controllers import PRESETS, Controller
from orchestrator.core.exit_codes import ExitCode
from orchestrator.simulation.robot_vs_robot import HANDSHAKE_S, HandResponse, simulate

_FORCE_PRESETS = [name for name, c in PRESETS.items() if isinstance(c, Controller)]


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the sim sub-commands."""
    sub = parser.add_subparsers(dest="sim", metavar="SIMULATION", required=True)
    rvr = sub.add_parser(
        "robot-vs-robot",
        help="two hands running force controllers against each other (thesis 5.7)",
        description="Simulate two robot hands shaking hands, each F = w*F_other(t-tau) + "
        "(1-w)*F_int, and compare with the analytic equilibrium (5.10-5.12).",
    )
    for side in ("a", "b"):
        rvr.add_argument(
            f"--{side}",
            choices=_FORCE_PRESETS,
            default="C4" if side == "a" else "C5",
            help=f"preset of hand {side.upper()} (default %(default)s)",
        )
        rvr.add_argument(
            f"--intrinsic-{side}", type=float, metavar="N", help=f"F_int of hand {side.upper()}"
        )
        rvr.add_argument(
            f"--weight-{side}", type=float, metavar="W", help=f"w of hand {side.upper()}, 0..1"
        )
    rvr.add_argument("--delay", type=float, default=0.12, help="tau in s (default %(default)s)")
    rvr.add_argument(
        "--seconds", type=float, default=HANDSHAKE_S, help="handshake length (default %(default)s)"
    )
    rvr.add_argument(
        "--time-constant",
        type=float,
        default=HandResponse.time_constant_s,
        help="hand force lag in s (default %(default)s)",
    )
    rvr.add_argument(
        "--max-rate",
        type=float,
        default=HandResponse.max_rate_n_per_s,
        help="hand top force rate in N/s (default %(default)s)",
    )
    rvr.add_argument("--json", action="store_true", help="print one JSON object")
    rvr.add_argument("--plot", metavar="FILE.png", help="draw both forces over time")


def _hand(args: argparse.Namespace, side: str) -> Controller:
    base = PRESETS[getattr(args, side)]
    assert isinstance(base, Controller)
    w = getattr(args, f"weight_{side}")
    f_int = getattr(args, f"intrinsic_{side}")
    custom = w is not None or f_int is not None
    return Controller(
        f"{side.upper()}({'custom' if custom else base.name})",
        base.w if w is None else w,
        base.F_int if f_int is None else f_int,
    )


def run(args: argparse.Namespace) -> int:
    """Run the chosen simulation."""
    try:
        a, b = _hand(args, "a"), _hand(args, "b")
        response = HandResponse(args.time_constant, args.max_rate)
        if not (response.time_constant_s > 0 and response.max_rate_n_per_s > 0):
            raise ValueError("--time-constant and --max-rate must be > 0")
        res = simulate(a, b, delay_s=args.delay, seconds=args.seconds, response=response)
    except ValueError as exc:
        print(f"handshake sim robot-vs-robot: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    if args.plot:
        _plot(res, a, b, args.plot)
    if args.json:
        out = {
            "force_a": res.final_a,
            "force_b": res.final_b,
            "equilibrium_a": res.equilibrium_a,
            "equilibrium_b": res.equilibrium_b,
            "converged": res.converged,
            "settle_s": res.settle_s,
            "seconds": args.seconds,
            "delay_s": args.delay,
            "a": {"w": a.w, "F_int": a.F_int},
            "b": {"w": b.w, "F_int": b.F_int},
        }
        print(json.dumps(out))
        return ExitCode.OK
    print(f"hand A: w={a.w:g} F_int={a.F_int:g} N    hand B: w={b.w:g} F_int={b.F_int:g} N")
    print(f"delay {args.delay * 1000:g} ms, handshake {args.seconds:g} s")
    print(f"final      F_A = {res.final_a:8.3f} N   F_B = {res.final_b:8.3f} N")
    print(f"analytic   F_A = {res.equilibrium_a:8.3f} N   F_B = {res.equilibrium_b:8.3f} N")
    print(f"|F_A - F_B| = {abs(res.final_a - res.final_b):.3f} N "
          f"(analytic {abs(res.equilibrium_a - res.equilibrium_b):.3f} N)")
    for note in res.notes:
        print(f"note: {note}")
    if res.converged:
        print(f"converged (within 1 % / 0.1 N) after {res.settle_s:.3f} s")
    else:
        print("NOT converged within the handshake; try --seconds 2")
    return ExitCode.OK


def _plot(res, a: Controller, b: Controller, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(res.t, res.force_a, label=f"F_A (w={a.w:g}, F_int={a.F_int:g} N)")
    ax.plot(res.t, res.force_b, label=f"F_B (w={b.w:g}, F_int={b.F_int:g} N)")
    ax.axhline(res.equilibrium_a, ls="--", lw=0.8, color="C0")
    ax.axhline(res.equilibrium_b, ls="--", lw=0.8, color="C1")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("force [N]")
    ax.set_title("Robot vs robot (dashed: analytic equilibrium 5.10-5.11)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
