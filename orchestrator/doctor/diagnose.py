"""Every check in order, for ``handshake doctor``, and the pre-flight ``run`` does with them."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from orchestrator.control import realtime as rt
from orchestrator.doctor import Check, failures
from orchestrator.doctor import checks as c
from orchestrator.doctor.host import Host
from orchestrator.doctor.probe import ProbeResult, timer_probe

if TYPE_CHECKING:
    from orchestrator.doctor.preflight import HostOptions

PROBE_S = 2.0
RUN_PROBE_S = 0.5  # before a run: enough to catch a machine that cannot keep 1 kHz


def diagnose(*, hand: str | None = None, sensors: str | None = None, protocol: Any = None,
             sessions: Path = Path("sessions"), host: Host | None = None,
             probe_s: float = PROBE_S, probe: ProbeResult | None = None,
             settings: rt.RealtimeSettings | None = None) -> list[Check]:
    """Check the host for a session of ``protocol`` (ports default to the protocol's)."""
    host = host or Host()
    if settings is None:
        settings = getattr(protocol, "realtime", None) or rt.RealtimeSettings()
    if protocol is not None:
        hand = hand or protocol.hardware.hand.url
        sensors = sensors or protocol.hardware.sensors.url
    out: list[Check] = []
    for role, port in (("hand", hand), ("sensors", sensors)):
        out.append(c.check_group(host, role, port))
        out.append(c.check_port(host, role, port))
    out.append(c.check_latency_timer(host, hand))
    out += c.check_limits(host, settings)
    out += c.check_kernel(host)
    if probe is None:
        prio = settings.priority or 80
        probe = timer_probe(probe_s, prio if host.fifo_probe(prio) is None else None)
    out.append(c.check_timer(probe, protocol.rate_hz if protocol is not None else 1000.0,
                             virtual=host.virtual))
    out.append(c.check_disk(host, sessions, protocol))
    out += c.check_clock(host)
    out += c.check_python()
    return out


def preflight(options: HostOptions, protocol: Any,
              settings: rt.RealtimeSettings | None = None) -> list[str]:
    """Before ``run`` opens a port: print the doctor's ✗ lines and refuse (exit 2) unless
    ``--force``. Returns the ✗ lines a forced start must record (empty when none)."""
    from orchestrator.run.launch import LaunchError

    found = failures(diagnose(hand=options.hand, sensors=options.sensors, protocol=protocol,
                              sessions=Path(options.sessions),
                              probe_s=RUN_PROBE_S, settings=settings))
    lines = [f.line() for f in found]
    if not lines:
        return []
    text = "\n".join(lines)
    if not options.force:
        raise LaunchError(f"{text}\nnot started (no port was opened): `handshake doctor` "
                          "found the problems above; fix them, or pass --force to start "
                          "anyway (recorded in the manifest)")
    print(f"{text}\nwarning: started with --force despite the problems above", file=sys.stderr)
    return lines


def record_forced(session: Any, lines: list[str]) -> None:
    """A forced start, in the manifest and the journal."""
    if lines:
        session.update_manifest(forced={"doctor_failures": lines})
        session.journal("operator", "forced_start", doctor_failures=lines)
