"""``handshake protocols``: the protocols that ship with handshake, and a way to copy one for
editing. Any command that takes a protocol file also takes a shipped protocol's name
(``handshake dry-run user_study``)."""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from orchestrator.core.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the protocols options."""
    parser.description = (
        "List the protocols shipped with handshake (each usable by name wherever a protocol "
        "file is asked for, e.g. `handshake dry-run user_study`), or copy one to edit it: "
        "`handshake protocols copy user_study protocols/local/`.")
    sub = parser.add_subparsers(dest="action", metavar="ACTION")
    sub.add_parser("list", help="list the shipped protocols (the default)")
    copy = sub.add_parser("copy", help="copy a shipped protocol to a file or folder to edit it")
    copy.add_argument("name", help="a shipped protocol's name, e.g. user_study")
    copy.add_argument("dest",
                      help="a folder (ending in / or existing: NAME.yaml is written there) or "
                           "a file name")
    copy.add_argument("--force", action="store_true", help="replace a file already there")
    parser.add_argument("--json", action="store_true", help="list as JSON, for scripts")


def run(args: argparse.Namespace) -> int:
    """List or copy."""
    if getattr(args, "action", None) == "copy":
        return _copy(args)
    return _list(bool(args.json))


def _list(as_json: bool) -> int:
    import json

    from orchestrator import shipped
    from orchestrator.commands import loaded_registry
    from orchestrator.protocol import ProtocolError, load_protocol

    reg = loaded_registry()
    rows = []
    for name in shipped.protocol_names():
        path = shipped.protocol_path(name)
        try:
            description = load_protocol(path or name, reg).description.strip().splitlines()[0]
        except (ProtocolError, IndexError):
            description = ""
        rows.append({"name": name, "description": description, "path": str(path)})
    if as_json:
        print(json.dumps(rows, indent=1))
        return ExitCode.OK
    from rich.console import Console
    from rich.table import Table

    table = Table(title="shipped protocols (use the name or copy one: handshake protocols "
                        "copy NAME protocols/local/)", title_justify="left")
    table.add_column("name", no_wrap=True)
    table.add_column("description")
    for row in rows:
        table.add_row(row["name"], row["description"])
    Console(file=sys.stdout, width=max(100, Console().width)).print(table)
    return ExitCode.OK


def _copy(args: argparse.Namespace) -> int:
    from orchestrator import shipped

    source = shipped.protocol_path(args.name)
    if source is None:
        print(f"handshake protocols copy: no shipped protocol {args.name!r}; allowed: "
              f"{', '.join(shipped.protocol_names())}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    dest = Path(args.dest)
    if dest.is_dir() or args.dest.endswith(("/", "\\")):
        dest = dest / source.name
    if dest.exists() and not args.force:
        print(f"handshake protocols copy: {dest} already exists; allowed: another name, or "
              "--force to replace it", file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, dest)
    except OSError as exc:
        print(f"handshake protocols copy: cannot write {dest} ({exc.strerror or exc})",
              file=sys.stderr)
        return ExitCode.FAILED
    print(f"copied {args.name} to {dest}; its name: is still '{args.name}', which names the "
          f"session folders: give your edited study a name of its own, then check it with: "
          f"handshake validate {dest}", file=sys.stderr)
    print(dest)
    return ExitCode.OK
