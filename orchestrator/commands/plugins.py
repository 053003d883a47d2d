"""``handshake plugins``: the experiment kinds, controller types, hand drivers and force sensors
this installation knows — the built-ins and those of every installed plug-in package
(docs/plugins.md, docs/devices.md)."""

from __future__ import annotations

import argparse
import json
import sys

from orchestrator.core.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the plugins options."""
    parser.description = (
        "List the phase kinds (usable as `kind:` in a protocol's phases), controller types "
        "(usable as `type:` under `controllers:`), hand drivers and force sensors (usable as "
        "`driver:` of a rig's devices), built in or added by installed packages through the "
        "handshake.phases, handshake.controllers, handshake.hands and handshake.sensors entry "
        "points. A package that fails to load is named, with exit code 2.")
    parser.add_argument("--json", action="store_true",
                        help="print the same list as JSON, for scripts")


def run(args: argparse.Namespace) -> int:
    """Print what is installed."""
    from orchestrator.commands import loaded_registry
    from orchestrator.devices import device_registry
    from orchestrator.protocol.registry import stray_entry_points

    entries = loaded_registry().entries() + device_registry().entries()
    for line in stray_entry_points():  # a typo in a group: its package is named, not lost
        print(f"handshake plugins: warning: {line}", file=sys.stderr)
    if args.json:
        print(json.dumps([{"name": e.name, "what": e.what, "package": e.package,
                           "version": e.version, "description": e.description,
                           **_declared(e.what, e.name)} for e in entries], indent=1))
        return ExitCode.OK
    from rich.console import Console
    from rich.table import Table

    table = Table(title="handshake plug-ins", title_justify="left")
    for col in ("name", "what", "package", "version"):
        table.add_column(col, no_wrap=True)  # names must stay whole to be copied
    table.add_column("description")
    for e in entries:
        declared = _declared(e.what, e.name)
        said = "; ".join(f"{key}: " + ", ".join(f"{p['name']}={p['default']}" for p in params)
                         for key, params in declared.items() if params)
        table.add_row(e.name, e.what, e.package, e.version,
                      e.description + (f" ({said})" if said else ""))
    Console(file=sys.stdout, width=max(120, Console().width)).print(table)
    return ExitCode.OK


def _declared(what: str, name: str) -> dict[str, list[dict[str, object]]]:
    """A device kind's ``settings`` (and a sensor's ``model_params``), each with its default,
    unit and help, as a rig profile may set them; nothing for a phase kind or controller."""
    from orchestrator.devices import HAND_WHAT, SENSOR_WHAT, device_registry

    reg = device_registry()
    kind: object = (reg.hands.get(name) if what == HAND_WHAT else
                    reg.sensors.get(name) if what == SENSOR_WHAT else None)
    if kind is None:
        return {}
    out = {}
    for field in ("settings", "model_params"):
        params = getattr(kind, field, None)
        if params is not None:
            out[field] = [{"name": p.name, "default": list(p.default) if isinstance(
                p.default, tuple) else p.default, "unit": p.unit, "help": p.help}
                for p in params]
    return out
