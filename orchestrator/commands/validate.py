"""``handshake validate FILE...``: check protocol files without opening any port.

Prints one summary line per valid file; otherwise every problem, one per line, as
``file:line:col: what is wrong; what is allowed``. Exit 0 when all are valid, 2 otherwise.
"""

from __future__ import annotations

import argparse
import sys

from orchestrator.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the validate options."""
    parser.add_argument("files", nargs="+", metavar="FILE", help="protocol YAML files")
    parser.add_argument("-q", "--quiet", action="store_true", help="print problems only")


def run(args: argparse.Namespace) -> int:
    """Validate each file; report all problems of all files."""
    from orchestrator.commands import loaded_registry
    from orchestrator.protocol import ProtocolError, load_protocol

    reg = loaded_registry()
    bad = 0
    for name in args.files:
        try:
            p = load_protocol(name, reg)
        except ProtocolError as exc:
            bad += 1
            for problem in exc.problems:
                print(problem, file=sys.stderr)
            continue
        if not args.quiet:
            kinds = ", ".join(ph.name for ph in p.phases)
            print(f"{name}: ok: {p.name}, {len(p.phases)} phase(s) [{kinds}], "
                  f"sha256 {p.sha256[:12]}")
    return ExitCode.BAD_INPUT if bad else ExitCode.OK
