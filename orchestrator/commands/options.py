"""The command-line options several commands share, and their typed form.

argparse stays in ``orchestrator.commands`` (an import-linter contract): each command adds its
options here, and turns the parsed Namespace into the frozen dataclasses the core takes
(``preflight.HostOptions``, ``lab.options.LabOptions``; a dry run's own are in
``commands/sim_options.py``). The argparse types make a bad value argparse's one-line error
(exit 2) naming the option, before anything runs.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from orchestrator.control import realtime as rt

if TYPE_CHECKING:
    from orchestrator.doctor.preflight import HostCheck, HostOptions
    from orchestrator.lab.options import LabOptions
    from orchestrator.run.realtime_request import RealtimeRequest


# ------------------------------------------------------------------ argparse types
def int_between(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse type: a whole number from ``lo`` to ``hi``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{value} is out of range; allowed: {lo} to {hi}")
        return value

    return parse


def fifo_priority(text: str) -> int:
    """An argparse type: a SCHED_FIFO priority a run may ask for (1-98)."""
    lo, hi = rt.PRIORITY_MIN, rt.PRIORITY_MAX
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a priority; use {lo}-{hi} "
                                         "(80 is usual)") from None
    if not lo <= value <= hi:
        raise argparse.ArgumentTypeError(f"{value} is outside {lo}-{hi} (the key and sensor "
                                         f"readers run one above it); use {lo}-{hi}, e.g. 80")
    return value


def sha_prefix(text: str) -> str:
    """An argparse type: the first 6 to 64 hex digits of a protocol's SHA-256 (the report's
    sessions table and `study status` show them)."""
    value = text.strip().lower()
    if not 6 <= len(value) <= 64 or any(c not in "0123456789abcdef" for c in value):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not the start of a SHA-256: give 6 to 64 hex digits, e.g. the "
            "8 shown after 'sha' in the error or the report")
    return value


# ------------------------------------------------------------------ a session's host checks
def add_host_arguments(parser: argparse.ArgumentParser, *, real_rig: bool) -> None:
    """The real-time options, and ``--force`` where the doctor runs (the real rig)."""
    if real_rig:
        parser.add_argument("--force", action="store_true",
                            help="start even when `handshake doctor` finds a problem (✗); the "
                                 "forced start and the problems are recorded in the manifest")
    g = parser.add_argument_group("real-time (Linux; docs/rig-pc.md)")
    g.add_argument("--rt", type=fifo_priority, metavar="PRIO", default=None,
                   help="run the control loop SCHED_FIFO at PRIO (1-98; the key and sensor "
                        "readers one above; overrides the protocol's realtime.priority). "
                        "Refused with exit 2, before any port opens, without the permission")
    g.add_argument("--rt-optional", action="store_true",
                   help="if the OS refuses --rt or the memory lock, run without them and record "
                        "the refusal in the manifest instead of stopping")
    g.add_argument("--lock-memory", action="store_true",
                   help="mlockall(MCL_CURRENT | MCL_FUTURE) once setup is done (as the "
                        "protocol's realtime.lock_memory)")


def realtime_request(args: argparse.Namespace) -> RealtimeRequest:
    """``--rt``, ``--rt-optional`` and ``--lock-memory``, typed."""
    from orchestrator.run.realtime_request import RealtimeRequest

    return RealtimeRequest(rt=args.rt, rt_optional=bool(args.rt_optional),
                           lock_memory=bool(args.lock_memory))


def host_options(args: argparse.Namespace) -> HostOptions:
    """What the host checks need from a session-starting command's options."""
    from orchestrator.doctor.preflight import HostOptions

    return HostOptions(request=realtime_request(args),
                       realtime=bool(getattr(args, "realtime", False)),
                       force=bool(getattr(args, "force", False)),
                       hand=getattr(args, "hand", None), sensors=getattr(args, "sensors", None),
                       sessions=Path(getattr(args, "sessions", None) or "sessions"))


def check_host(args: argparse.Namespace, protocol_path: str | Path, *, real_rig: bool,
               registry: Any) -> HostCheck:
    """``preflight.check_host`` on this command's options; the real-time plan is kept as
    ``args.realtime_plan`` for the run."""
    from orchestrator.doctor import preflight

    check = preflight.check_host(host_options(args), protocol_path, real_rig=real_rig,
                                 registry=registry)
    args.realtime_plan = check.plan
    return check


# ------------------------------------------------------------------ Lab Streaming Layer
def add_lsl_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the LSL options to a command that runs a protocol."""
    g = parser.add_argument_group("Lab Streaming Layer (needs: pip install "
                                  "'handshake-orchestrator[lsl]')")
    g.add_argument("--lsl", action="store_true",
                   help="publish the streams handshake-sensors, handshake-hand and "
                        "handshake-markers (as the protocol's lsl: enabled: true)")
    g.add_argument("--lsl-listen", metavar="NAME", action="append", default=[],
                   help="record the markers of another LSL stream called NAME into "
                        "journal.jsonl, with both clocks (repeatable)")
    g.add_argument("--lsl-wait", metavar="SECONDS", type=float, default=None,
                   help="before the first trial, wait up to SECONDS for an inlet "
                        "(LabRecorder) on every outlet and for the --lsl-listen streams "
                        "(default: the protocol's, else 0; on resume 15 when an inlet was "
                        "connected before)")


def lab_options(args: argparse.Namespace) -> LabOptions:
    """The LSL options, typed."""
    from orchestrator.lab.options import LabOptions

    return LabOptions(lsl=bool(getattr(args, "lsl", False)),
                      listen=tuple(getattr(args, "lsl_listen", None) or ()),
                      wait_s=getattr(args, "lsl_wait", None),
                      hand=getattr(args, "hand", None), sensors=getattr(args, "sensors", None))
