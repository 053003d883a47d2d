"""What a command that starts a session checks before anything opens, in one place for ``run``,
``dry-run``, ``resume`` and any later command that starts sessions (``study next``):

    add_arguments(parser, real_rig=True)        # --rt, --rt-optional, --lock-memory, --force
    forced = check_host(args, protocol_path, real_rig=True)   # LaunchError (exit 2) here:
                                                # no session folder made, no port opened
    prepared = prepare_new(...)                 # or prepare_resume(...)
    record(args, prepared.session, forced)      # the request, refusals, a forced start
    ... execute(..., around=wrap_around(args.realtime_plan, around))

On the real rig it checks the real-time permission (``orchestrator.realtime``) and runs the
doctor (``orchestrator.doctor``), refusing on a ✗ unless ``--force``; on the simulated rig only
the real-time permission (the protocol's ``realtime:`` section applies with ``--realtime``).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def add_arguments(parser: argparse.ArgumentParser, *, real_rig: bool) -> None:
    """The real-time options, and ``--force`` where the doctor runs (the real rig)."""
    from orchestrator.realtime import add_arguments as add_realtime_arguments

    if real_rig:
        from orchestrator.doctor.diagnose import add_force_argument

        add_force_argument(parser)
    add_realtime_arguments(parser)


def check_host(args: argparse.Namespace, protocol_path: str | Path, *,
               real_rig: bool, registry: Any = None) -> list[str]:
    """Check before anything opens; the real-time plan is kept as ``args.realtime_plan``.
    Returns the doctor's ✗ lines a ``--force`` start must record (empty when none)."""
    from orchestrator.launch import load_checked_protocol
    from orchestrator.realtime import plan_from_args

    protocol = load_checked_protocol(protocol_path, registry)
    use_protocol = real_rig or bool(getattr(args, "realtime", False))
    args.realtime_plan = plan_from_args(args, protocol, use_protocol=use_protocol)
    if not real_rig:
        return []
    from orchestrator.doctor.diagnose import preflight

    plan = args.realtime_plan
    return preflight(args, protocol, plan.settings if plan is not None else None)


def record(args: argparse.Namespace, session: Any, forced: list[str]) -> None:
    """What ``check_host`` found, in the session's manifest and journal."""
    from orchestrator.doctor.diagnose import record_forced

    plan = getattr(args, "realtime_plan", None)
    if plan is not None:
        plan.record(session)
    record_forced(session, forced)
