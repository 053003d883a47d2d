"""``handshake validate FILE... [--rig RIG]``: check protocol files and rig profiles without
opening any port.

A protocol is checked on its own and then on the rig profile (``--rig``, else the default one,
docs/rig.md): a rig safety bound looser than the protocol's, or a phase that needs more of the
force sensor than the rig's gives, is refused too. A rig profile given as a FILE is checked on
its own. Prints one summary line per valid file; otherwise every problem, one per line, as
``file:line:col: what is wrong; what is allowed``. Exit 0 when all are valid, 2 otherwise.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from orchestrator.core.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the validate options."""
    parser.add_argument("files", nargs="+", metavar="FILE",
                        help="protocol YAML files, or rig profiles (a file with devices: and "
                             "no phases:)")
    parser.add_argument("-q", "--quiet", action="store_true", help="print problems only")
    from orchestrator.commands import rig_option

    rig_option.add_argument(parser, real=True)


def _is_rig(name: str) -> bool:
    """A rig profile rather than a protocol: a mapping with ``devices:`` and no ``phases:``;
    or the bare name of a shipped rig profile (``sim``)."""
    import yaml

    from orchestrator import shipped

    if not Path(name).exists() and len(Path(name).parts) == 1:
        return shipped.rig_path(name) is not None and shipped.protocol_path(name) is None
    try:
        data = yaml.safe_load(Path(name).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError, RecursionError):
        return False  # the protocol loader says what is wrong with it
    return isinstance(data, dict) and "devices" in data and "phases" not in data


def run(args: argparse.Namespace) -> int:
    """Validate each file; report all problems of all files."""
    from orchestrator.commands import loaded_registry
    from orchestrator.protocol import ProtocolError, load_protocol
    from orchestrator.rigfile import RigError, load_rig
    from orchestrator.rigfile.capability import rig_problems_for
    from orchestrator.rigfile.locate import choose, load_chosen
    from orchestrator.run.launch import LaunchError

    reg = loaded_registry()
    bad = 0
    rig = None
    for name in args.files:
        if _is_rig(name):
            try:
                r = load_rig(name)
            except RigError as exc:
                bad += 1
                for problem in exc.problems:
                    print(problem, file=sys.stderr)
                continue
            if not args.quiet:
                print(f"{name}: ok: {r.title}, hand {r.hand.driver} on {r.hand.port}, "
                      f"sensors {r.sensors.driver} on {r.sensors.port}, sha256 "
                      f"{r.sha256[:12]}")
            continue
        try:
            p = load_protocol(name, reg)
        except ProtocolError as exc:
            bad += 1
            for problem in exc.problems:
                print(problem, file=sys.stderr)
            continue
        if rig is None:
            try:
                rig = load_chosen(choose(args.rig, real=True))
            except LaunchError as exc:  # the rig profile's own problems, once
                print(exc, file=sys.stderr)
                return ExitCode.BAD_INPUT
        problems = rig_problems_for(p, rig)
        if problems:
            bad += 1
            for problem in problems:
                print(problem, file=sys.stderr)
            continue
        if not args.quiet:
            kinds = ", ".join(ph.name for ph in p.phases)
            print(f"{name}: ok: {p.name}, {len(p.phases)} phase(s) [{kinds}], "
                  f"sha256 {p.sha256[:12]}, on {rig.title}")
    return ExitCode.BAD_INPUT if bad else ExitCode.OK
