"""The ``handshake`` command: one sub-command per job, each in ``orchestrator.commands.<name>``.

Each command module defines ``configure(parser)`` and ``run(args) -> int``. Modules are
imported lazily so ``handshake --help`` is instant and a broken optional piece cannot stop
the emergency-relevant commands from starting.

Exit codes (``orchestrator.core.exit_codes.ExitCode``): 0 done, 1 failed, 2 bad input (protocol,
participant id, arguments), 3 emergency stop (``x``), 130 interrupted (Ctrl-C / SIGTERM).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from orchestrator import __version__
from orchestrator.core.exit_codes import ExitCode, legend

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "dry-run": ("dry_run", "run a protocol on the simulated rig (emulated devices, participant)"),
    "run": ("run", "run a protocol on the real rig"),
    "resume": ("resume", "continue an interrupted session at the interrupted trial"),
    "validate": ("validate", "check protocol files without opening any port"),
    "protocols": ("protocols", "list the shipped protocols, or copy one to edit it"),
    "schema": ("schema", "print the JSON Schema of the protocol format"),
    "diagram": ("diagram", "print the state machine of a protocol (mermaid or dot)"),
    "analyze": ("analyze", "turn recordings into the report, tables and figures"),
    "calibrate": ("calibrate", "fit the FSR cubic or the force map from recordings"),
    "sim": ("sim", "simulations without hardware (robot-vs-robot)"),
    "emulate": ("emulate", "serve an emulated qb-hand, fsr-board or plug-in device on a pty"),
    "ports": ("ports", "list serial ports, marking a likely SoftHand and Arduino"),
    "rig": ("rig", "the rig profile: write one from the ports found, show effective values"),
    "plugins": ("plugins", "list the experiment kinds and controller types, with their packages"),
    "doctor": ("doctor", "check this PC before a session (ports, limits, timer latency, ...)"),
    "study": ("study", "a whole study: roster, counterbalanced orders, progress, one report"),
    "schedule": ("schedule", "print the frozen trial order a participant will get"),
    "export": ("export", "write sessions in another format (--to mcap, for Foxglove)"),
    "xdf": ("xdf", "cut an LSL recording (XDF) by trial: EMG, motion capture, ... per trial"),
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command configured."""
    parser = argparse.ArgumentParser(
        prog="handshake",
        description="Closed-loop human-robot handshake studies: calibrate, run, dry-run, analyse.",
        epilog=f"Exit codes: {legend()}.",
    )
    parser.add_argument("--version", action="version", version=f"handshake {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
        try:
            module = importlib.import_module(f"orchestrator.commands.{module_name}")
        except ModuleNotFoundError as exc:  # a command not built yet must not break the others
            if exc.name != f"orchestrator.commands.{module_name}":
                raise
            sp.set_defaults(_missing=name)
            continue
        module.configure(sp)
        sp.set_defaults(_run=module.run)
    return parser


# the commands that open devices: each builds the device registry before anything else
DEVICE_COMMANDS = ("run", "dry-run", "resume", "emulate", "validate")


def main(argv: list[str] | None = None) -> ExitCode:
    """Entry point of the ``handshake`` console script."""
    from orchestrator.operator.signals import Terminated, sigterm_as_interrupt

    words = list(sys.argv[1:] if argv is None else argv)
    first = next((w for w in words if not w.startswith("-")), None)
    try:
        with sigterm_as_interrupt():  # SIGTERM before a run's own handling ends as Ctrl-C
            return _command(argv, first)
    except KeyboardInterrupt as exc:  # outside a run's own handling (loading, planning, ...)
        how = "SIGTERM" if isinstance(exc, Terminated) else "Ctrl-C"
        print(f"\nhandshake{' ' + first if first else ''}: interrupted ({how})",
              file=sys.stderr)
        return ExitCode.INTERRUPTED
    finally:
        if argv is None:  # the program itself, about to exit: see _skip_last_collection
            _skip_last_collection()


def _command(argv: list[str] | None, first: str | None) -> ExitCode:
    """Parse ``argv`` and run its command; a broken plug-in is one line, exit 2."""
    from orchestrator.protocol.registry import PluginError

    try:  # a command's options may read the registry (the analysis's kinds)
        if first == "emulate":  # its choices are the device plug-ins: a broken one is named
            from orchestrator.devices import device_registry

            device_registry()
        parser = build_parser()
    except PluginError as exc:  # a broken plug-in: refused before anything else
        print(f"handshake{' ' + first if first == 'emulate' else ''}: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return ExitCode.BAD_INPUT
    if getattr(args, "_missing", None):
        print(f"handshake {args._missing}: not available in this build", file=sys.stderr)
        return ExitCode.FAILED
    try:
        if args.command in DEVICE_COMMANDS:  # a broken device plug-in: refused before any port
            from orchestrator.devices import device_registry

            device_registry()
        return ExitCode(args._run(args) or ExitCode.OK)
    except PluginError as exc:  # a broken plug-in: refused before any port opens
        print(f"handshake {args.command}: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT


def _skip_last_collection() -> None:
    """The interpreter's last garbage collection after a run took 0.6-2 s (measured after a
    realtime dry run), so Ctrl-C took that long to give the prompt back. Everything that must
    be written is closed by now; what is left is freed by the exit itself."""
    import gc

    gc.freeze()


if __name__ == "__main__":
    raise SystemExit(main())
