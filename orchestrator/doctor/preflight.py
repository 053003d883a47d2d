"""What a command that starts a session checks before anything opens, in one place for ``run``,
``dry-run``, ``resume`` and any later command that starts sessions (``study next``):

    options = HostOptions(...)                  # the command's typed options (commands/options.py)
    check = check_host(options, protocol_path, real_rig=True)   # LaunchError (exit 2) here:
                                                # no session folder made, no port opened
    prepared = prepare_new(...)                 # or prepare_resume(...)
    record(check, prepared.session)             # the request, refusals, a forced start
    ... execute(..., around=wrap_around(check.plan, around))

On the real rig it checks the real-time permission (``orchestrator.run.realtime_request``)
and runs the doctor (``orchestrator.doctor``), refusing on a ✗ unless ``--force``; on the
simulated rig only the real-time permission (the protocol's ``realtime:`` section applies
with ``--realtime``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.run.realtime_request import RealtimePlan, RealtimeRequest


@dataclass(frozen=True)
class HostOptions:
    """What a session-starting command's options ask of this computer: the real-time request,
    ``--realtime`` (a dry run at wall-clock speed), ``--force`` past the doctor's ✗ lines, the
    ports and the sessions folder the doctor checks."""

    request: RealtimeRequest = RealtimeRequest()
    realtime: bool = False
    force: bool = False
    hand: str | None = None
    sensors: str | None = None
    sessions: Path = Path("sessions")


@dataclass(frozen=True)
class HostCheck:
    """What ``check_host`` found: the real-time plan (None when nothing real-time is asked)
    and the doctor's ✗ lines a ``--force`` start must record."""

    plan: RealtimePlan | None = None
    forced: list[str] = field(default_factory=list)


def check_host(options: HostOptions, protocol_path: str | Path, *,
               real_rig: bool, registry: Any = None) -> HostCheck:
    """Check before anything opens (LaunchError, exit 2, on a refusal)."""
    from orchestrator.run.launch import load_checked_protocol
    from orchestrator.run.realtime_request import plan_for

    protocol = load_checked_protocol(protocol_path, registry)
    use_protocol = real_rig or options.realtime
    plan = plan_for(options.request, protocol, use_protocol=use_protocol)
    if not real_rig:
        return HostCheck(plan)
    from orchestrator.doctor.diagnose import preflight

    return HostCheck(plan, preflight(options, protocol,
                                     plan.settings if plan is not None else None))


def record(check: HostCheck, session: Any) -> None:
    """What ``check_host`` found, in the session's manifest and journal."""
    from orchestrator.doctor.diagnose import record_forced

    if check.plan is not None:
        check.plan.record(session)
    record_forced(session, check.forced)
