"""The ``--rig FILE`` option the commands that run or check a protocol share, and the
command line's own values (the top layer of ``rigfile.layers``)."""

from __future__ import annotations

import argparse
from typing import Any

REAL_HELP = ("rig profile (docs/rig.md): its devices, calibration and safety bounds; a file, "
             "or a shipped rig's name ({names}) (default: $HANDSHAKE_RIG, else ./rig.yaml, "
             "else ~/.config/handshake/rig.yaml, else the shipped simulated rig 'sim')")
DRY_HELP = ("rig profile (docs/rig.md) whose settings and calibration the simulated devices "
            "use; a file, or a shipped rig's name ({names}) (default: $HANDSHAKE_RIG, else "
            "the shipped simulated rig 'sim')")


def add_argument(parser: argparse.ArgumentParser, *, real: bool) -> None:
    """``--rig FILE``; ``real``: the command may drive the real rig (the help says where the
    default profile is looked for)."""
    from orchestrator import shipped

    names = ", ".join(shipped.rig_names())
    parser.add_argument("--rig", metavar="FILE|NAME", default=None,
                        help=(REAL_HELP if real else DRY_HELP).format(names=names))


def rig_of(args: argparse.Namespace, *, real: bool) -> Any:
    """The rig profile the command uses (LaunchError with every problem, exit 2)."""
    from orchestrator.rigfile.locate import rig_for

    return rig_for(getattr(args, "rig", None), real=real)


def cli_values(args: argparse.Namespace) -> dict[str, Any]:
    """The values the command line sets over every other layer."""
    return {opt: getattr(args, name, None) for opt, name in
            (("--hand", "hand"), ("--sensors", "sensors"), ("--seed", "seed"))
            if getattr(args, name, None) is not None}
