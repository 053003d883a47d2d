"""``handshake schema [--rig] [--out FILE]``: the JSON Schema (Draft 2020-12) of the protocol
format (with ``--rig``: of the rig profile, docs/rig.md), for editors (e.g. the YAML language
server's ``# yaml-language-server: $schema=...``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from orchestrator.core.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the schema options."""
    parser.add_argument("--out", metavar="FILE", help="write to FILE instead of stdout")
    parser.add_argument("--rig", action="store_true",
                        help="the rig profile's schema instead of the protocol's")


def run(args: argparse.Namespace) -> int:
    """Print or write the schema."""
    from orchestrator.commands import loaded_registry
    from orchestrator.protocol import json_schema
    from orchestrator.rigfile import rig_schema

    text = json.dumps(rig_schema() if args.rig else json_schema(loaded_registry()),
                      indent=2) + "\n"
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")
    else:
        print(text, end="")
    return ExitCode.OK
