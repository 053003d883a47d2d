"""``handshake diagram FILE``: the protocol's state machine as Mermaid or Graphviz dot."""

from __future__ import annotations

import argparse
import sys

from orchestrator.core.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the diagram options."""
    parser.add_argument("protocol", help="protocol YAML file")
    parser.add_argument("--format", choices=("mermaid", "dot"), default="mermaid",
                        help="mermaid (paste into Markdown) or dot (render with Graphviz)")
    parser.add_argument("--participant", default="P00",
                        help="participant id used to draw the schedule (default P00)")


def run(args: argparse.Namespace) -> int:
    """Print the diagram of the protocol's machine."""
    from orchestrator.commands import loaded_registry
    from orchestrator.protocol.schedule import build_schedule
    from orchestrator.run.launch import LaunchError, load_checked_protocol
    from orchestrator.run.machine import diagram

    try:
        protocol = load_checked_protocol(args.protocol, loaded_registry())
    except LaunchError as exc:
        print(exc, file=sys.stderr)
        return ExitCode(exc.exit_code)
    schedule = build_schedule(protocol, args.participant)
    print(diagram(schedule.trials, protocol.kind_of, protocol.name, args.format))
    return ExitCode.OK
