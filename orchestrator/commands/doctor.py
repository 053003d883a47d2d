"""``handshake doctor [--hand PORT] [--sensors PORT] [--protocol FILE] [--json]``: check the
rig PC before a session, one line per check (✓ fine, ⚠ worse than it should be, ✗ a run would
fail or miss its timing), each with how to fix it. Exit 0 when nothing is ✗, else 1."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from orchestrator.commands import refuses_on_launch_error
from orchestrator.core.exit_codes import ExitCode


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the doctor options."""
    parser.add_argument("--hand", help="the SoftHand's port, e.g. /dev/ttyUSB0 "
                                       "(default: the protocol's, with --protocol)")
    parser.add_argument("--sensors", help="the sensor board's port, e.g. /dev/ttyACM0")
    parser.add_argument("--protocol", help="judge the limits and the disk space against this "
                                           "protocol (its realtime: section, its trial files)")
    parser.add_argument("--sessions", type=Path, default=Path("sessions"),
                        help="where the session folders will go (default ./sessions)")
    parser.add_argument("--probe-seconds", type=float, default=2.0,
                        help="length of the timer-latency probe (default 2)")
    parser.add_argument("--json", action="store_true", help="print the checks as JSON")


@refuses_on_launch_error
def run(args: argparse.Namespace) -> int:
    """Run every check and print them."""
    from orchestrator.commands import loaded_registry
    from orchestrator.doctor import MARKS, failures
    from orchestrator.doctor.diagnose import diagnose
    from orchestrator.run.launch import load_checked_protocol

    protocol = (load_checked_protocol(args.protocol, loaded_registry()) if args.protocol
                else None)
    found = diagnose(hand=args.hand, sensors=args.sensors, protocol=protocol,
                     sessions=args.sessions, probe_s=max(0.05, args.probe_seconds))
    bad = failures(found)
    hardware = protocol.hardware if protocol is not None else None
    unchecked = [role for role, port in (
        ("hand", args.hand or (hardware.hand.url if hardware else None)),
        ("sensors", args.sensors or (hardware.sensors.url if hardware else None))) if not port]
    if args.json:
        print(json.dumps({"ok": not bad, "ports_unchecked": unchecked,
                          "checks": [c.as_dict() for c in found]}, indent=2))
    else:
        for c in found:
            print(c.line())
        n_warn = sum(c.status == "warn" for c in found)
        print(f"\n{len(bad)} {MARKS['fail']}, {n_warn} {MARKS['warn']}: " + verdict(bad, unchecked))
    return ExitCode.FAILED if bad else ExitCode.OK


def verdict(bad: list, unchecked: list[str]) -> str:
    """The last line's words: ready only when nothing failed and both ports were checked."""
    if bad:
        return "fix the ✗ lines before a session"
    if unchecked:
        flags = " ".join(f"--{role} PORT" for role in unchecked)
        return (f"this computer is ready, but the {' and '.join(unchecked)} port"
                f"{'s were' if len(unchecked) > 1 else ' was'} not checked; run again with "
                f"{flags} (see `handshake ports`) or --protocol FILE before a session")
    return "ready for a session"
