"""``handshake rig init`` writes a rig profile from the serial ports it finds (as their
``/dev/serial/by-id/`` paths); ``handshake rig show [PROTOCOL]`` prints the effective values
of a run, with the layer (protocol < rig < participant < command line) and the ``file:line``
each one comes from (docs/rig.md)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from orchestrator.commands import refuses_on_launch_error
from orchestrator.core.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add ``init`` and ``show``."""
    from orchestrator.commands import rig_option

    sub = parser.add_subparsers(dest="what", metavar="WHAT", required=True)
    init = sub.add_parser("init", help="write a rig profile from the ports found (by-id paths)",
                          description="Write a rig profile naming the SoftHand's and the "
                          "sensor board's ports as /dev/serial/by-id/ paths (stable across "
                          "replugging), with the thesis's calibration until your own fits "
                          "replace it (handshake calibrate ... --rig FILE).")
    init.add_argument("--out", type=Path, default=Path("rig.yaml"),
                      help="where to write it (default ./rig.yaml, which `handshake run` "
                           "finds by itself)")
    init.add_argument("--name", default="lab", help="the rig's name (default lab)")
    init.add_argument("--hand", help="the SoftHand's port, when it is not found")
    init.add_argument("--sensors", help="the sensor board's port, when it is not found")
    init.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    show = sub.add_parser("show", help="the effective values and where each comes from",
                          description="Print every effective value of a run (hardware, "
                          "calibration, safety) with its layer and file:line: the protocol's, "
                          "the rig profile's, the participant's or the command line's.")
    show.add_argument("protocol", nargs="?", default=None,
                      help="a protocol file or shipped name (default: the rig alone)")
    rig_option.add_argument(show, real=True)
    show.add_argument("--hand", help="preview a --hand port given on the command line")
    show.add_argument("--sensors", help="preview a --sensors port")
    show.add_argument("--json", action="store_true", help="print JSON instead of a table")


@refuses_on_launch_error
def run(args: argparse.Namespace) -> int:
    return _init(args) if args.what == "init" else _show(args)


def _init(args: argparse.Namespace) -> int:
    from hardware.ports import ARDUINO, SOFTHAND, scan
    from orchestrator.recording.storage import atomic_write_text
    from orchestrator.rigfile import RigError, parse_rig
    from orchestrator.rigfile.init import by_id_links, pick, profile_text, stable
    from orchestrator.run.launch import LaunchError

    if args.out.exists() and not args.force:
        raise LaunchError(f"{args.out} exists; pass --force to overwrite it, or --out FILE")
    guesses = scan()
    links = by_id_links()
    ports, notes = {}, []
    for option, kind, what in (("hand", SOFTHAND, "SoftHand"), ("sensors", ARDUINO,
                                                                "sensor board")):
        given = getattr(args, option)
        found = pick(guesses, kind)
        if given is None and found is None:
            raise LaunchError(f"no {what} among the serial ports (`handshake ports` lists "
                              f"them); plug it in, or pass --{option} PORT")
        device = given or found.device  # type: ignore[union-attr]
        ports[option] = stable(device, links)
        if ports[option] == device and not device.startswith("/dev/serial/by-id/"):
            notes.append(f"{what}: {device} has no /dev/serial/by-id/ link; its name may "
                         "change when replugged")
        elif found is not None and given is None:
            notes.append(f"{what}: {device} ({found.reason})")
    text = profile_text(args.name, ports["hand"], ports["sensors"], notes)
    try:
        parse_rig(text, str(args.out))
    except RigError as exc:
        raise LaunchError("\n".join(str(p) for p in exc.problems)) from None
    atomic_write_text(args.out, text, prefix=".rig-", session_file=False)
    print(f"wrote {args.out}: hand {ports['hand']}, sensors {ports['sensors']}")
    for n in notes:
        print(f"  {n}")
    return ExitCode.OK


def _show(args: argparse.Namespace) -> int:
    from orchestrator.commands.rig_option import cli_values, rig_of
    from orchestrator.protocol import parse_text
    from orchestrator.run.launch import load_checked_protocol, on_rig

    rig = rig_of(args, real=True)
    protocol = (load_checked_protocol(args.protocol) if args.protocol else
                parse_text("name: none\nphases: [{kind: calibrate_q0}]\n", "(no protocol)"))
    lay = on_rig(protocol, rig, cli=cli_values(args))
    if args.json:
        print(json.dumps({"rig": {"name": rig.name, "file": rig.shown, "sha256": rig.sha256},
                          "protocol": str(protocol.path) if args.protocol else None,
                          "effective": lay.effective_json(),
                          "overrides": list(lay.overrides)}, indent=2))
        return ExitCode.OK
    from rich.table import Table

    from orchestrator.operator.table_console import table_console

    title = rig.title + (f" with {protocol.path}" if args.protocol else "")
    table = Table(title=title)
    # a key is copied into a rig file as it is: never cut; the rest folds on a narrow screen
    table.add_column("key", no_wrap=True, min_width=max(map(len, lay.values), default=3))
    for col in ("value", "layer", "from"):
        table.add_column(col, overflow="fold")
    for key, v in sorted(lay.values.items()):
        table.add_row(key, json.dumps(v.as_json()["value"]), v.layer, v.at)
    table_console().print(table)
    note = lay.override_note()
    if note:
        print(note, file=sys.stderr)
    from orchestrator import shipped

    print(f"shipped rigs (--rig NAME): {', '.join(shipped.rig_names())}")
    return ExitCode.OK
