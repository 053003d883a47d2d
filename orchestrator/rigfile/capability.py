"""The validate-time check of a protocol against a rig: every phase's kind declares what its
trials need of the force sensor (``Roles.needs``), the rig's sensor kind says what it gives
(``SensorKind.channels(settings)`` and ``.reports``); a phase that needs more is refused at
its ``kind:`` with the rig's device line. The protocol's own checks that read the sensor
(a load cell on a channel the board streams, a watchdog longer than two frames) run again
with the rig's sensor settings."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from orchestrator.protocol.model import Protocol
from orchestrator.rigfile.layers import given
from orchestrator.rigfile.profile import RigProfile
from orchestrator.spec.problems import Problem


@dataclass(frozen=True, slots=True)
class SensorGives:
    """What the rig's sensor gives: its channel count and whether it reports raw counts."""

    driver: str
    channels: int
    reports: Literal["counts", "newtons"]


def _builtin_fsr(settings: dict[str, Any]) -> int:
    return int(settings.get("channels", 3))


def _kind_of(driver: str) -> tuple[Callable[[dict[str, Any]], int], str] | None:
    """The sensor kind's ``channels`` and ``reports``: from the device registry, or the
    built-in FSR board's own rule before the registry exists; None for an unknown driver."""
    try:
        from orchestrator.devices import device_registry  # type: ignore[import-not-found]
    except ImportError:
        return (_builtin_fsr, "counts") if driver == "fsr_board" else None
    kind = device_registry().sensors.get(driver)
    if kind is None:
        return None
    return kind.channels, kind.reports


def sensor_gives(rig: RigProfile) -> SensorGives | None:
    """What the rig's sensor gives, or None when its driver is not installed (the rig's own
    check names the driver's line)."""
    found = _kind_of(rig.sensors.driver)
    if found is None:
        return None
    channels, reports = found
    if channels is not _builtin_fsr:  # the kind's own code: a raise is its package's fault
        from orchestrator.devices import SENSOR_WHAT
        from orchestrator.devices.hooks import kind_call

        count = kind_call(SENSOR_WHAT, rig.sensors.driver, "channels()", channels,
                          rig.sensors.settings)
    else:
        count = channels(rig.sensors.settings)
    return SensorGives(rig.sensors.driver, int(count),
                       "newtons" if reports == "newtons" else "counts")


def _words(n: int, raw: bool) -> str:
    return f"{'raw counts on ' if raw else ''}{n} force channel{'s' if n != 1 else ''}"


def capability_problems(protocol: Protocol, rig: RigProfile) -> list[Problem]:
    """Every phase that needs more of the force sensor than the rig's gives, at its kind:."""
    gives = sensor_gives(rig)
    if gives is None:
        return []
    data, doc = given(protocol)
    if doc is None:
        return []
    device = rig.at(("devices", "sensors"))
    out: list[Problem] = []
    for i, spec in enumerate(protocol.phases):
        needs = protocol.kind_of(spec.name).roles.needs  # resolved when it was built
        short = needs.force_channels > gives.channels
        raw = needs.raw_counts and gives.reports != "counts"
        if not (short or raw):
            continue
        want = _words(needs.force_channels, needs.raw_counts)
        line, col = doc.locate(("phases", i, "kind"), key=True)
        has = f"{gives.channels} channel{'s' if gives.channels != 1 else ''}" + (
            " in newtons" if gives.reports == "newtons" else " of raw counts")
        out.append(Problem(str(protocol.path), line, col,
                           f"phase '{spec.name}' (kind {spec.kind}) needs {want}; the "
                           f"rig's sensors ({gives.driver}, {device}) give {has}; allowed: "
                           f"a rig profile whose sensor gives {want} (--rig FILE), or a "
                           "protocol without this phase"))
    return out + _rechecked(protocol, rig, data, doc)


def _rechecked(protocol: Protocol, rig: RigProfile, data: dict[str, Any], doc: Any
               ) -> list[Problem]:
    """The protocol's own checks once more, with the rig's sensor settings where the
    protocol gives none; only what the rig's values newly cause is kept."""
    from orchestrator.protocol.checks import semantic_problems

    settings = {k: v for k, v in rig.sensors.settings.items() if k in ("channels", "rate_hz")}
    rate = _frame_rate(rig)
    if rate is not None:  # the kind says its frame rate, whatever its setting is called
        settings["rate_hz"] = rate
    mine = dict((data.get("hardware") or {}).get("sensors") or {})
    overlay_sensors = {**settings, **mine}
    if overlay_sensors == mine:
        return []
    overlay = {**data, "hardware": {**(data.get("hardware") or {}), "sensors": overlay_sensors}}
    before = set(semantic_problems(doc, data, protocol.plugins))
    where = rig.at(("devices", "sensors", "settings"))
    return [Problem(p.file, p.line, p.col, f"{p.message} (the rig's sensor settings: {where})")
            for p in semantic_problems(doc, overlay, protocol.plugins) if p not in before]


def _frame_rate(rig: RigProfile) -> float | None:
    """The rig's sensor frame rate as its kind states it (``SensorKind.frame_rate``)."""
    try:
        from orchestrator.devices import SENSOR_WHAT, device_registry
        from orchestrator.devices.hooks import kind_call
    except ImportError:
        return None
    kind = device_registry().sensors.get(rig.sensors.driver)
    if kind is None:
        return None
    return kind_call(SENSOR_WHAT, kind.name, "rate_hz()", kind.frame_rate, rig.sensors.settings)


def rig_problems_for(protocol: Protocol, rig: RigProfile) -> list[Problem]:
    """Everything that refuses ``protocol`` on ``rig`` before any port opens: a rig safety
    bound looser than the protocol's, and a phase the rig's sensor cannot serve."""
    from orchestrator.rigfile.layers import safety_problems

    return safety_problems(protocol, rig) + capability_problems(protocol, rig)
