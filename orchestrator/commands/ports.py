"""``handshake ports``: list serial ports, marking a likely SoftHand and a likely Arduino."""

from __future__ import annotations

import argparse
import json

from rich.console import Console
from rich.table import Table

from hardware.ports import ARDUINO, SOFTHAND, PortGuess, scan
from orchestrator.core.exit_codes import ExitCode
from orchestrator.operator.table_console import table_console

_LABEL = {SOFTHAND: "SoftHand", ARDUINO: "Arduino"}


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ports options."""
    parser.add_argument("--json", action="store_true", help="print a JSON list instead")


def _kind(g: PortGuess) -> str:
    label = _LABEL.get(g.kind, "")
    if not label:
        return ""
    return f"likely {label}" if g.likely else f"maybe {label}"


def render(guesses: list[PortGuess], console: Console) -> None:
    """The table an operator reads."""
    if not guesses:
        console.print("no serial ports found (is the cable plugged in? is the user in 'dialout'?)")
        return
    table = Table(title="serial ports")
    for col in ("device", "is", "why", "vid:pid", "manufacturer", "product", "serial"):
        table.add_column(col)
    for g in guesses:
        ids = f"{g.vid:04x}:{g.pid or 0:04x}" if g.vid is not None else ""
        table.add_row(
            g.device, _kind(g), g.reason, ids,
            g.manufacturer or "", g.product or "", g.serial_number or "",
        )  # fmt: skip
    console.print(table)


def run(args: argparse.Namespace) -> int:
    """List the ports."""
    guesses = scan()
    if args.json:
        print(json.dumps([g.to_json() for g in guesses], indent=2))
    else:
        render(guesses, table_console())
    return ExitCode.OK
