"""Validated data -> the typed, frozen :class:`Protocol` (defaults applied; each phase built by
its kind)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from orchestrator.control.controllers import shorthand_type
from orchestrator.control.realtime import RealtimeSettings  # the `realtime:` section
from orchestrator.protocol.model import (
    CORE_DEFAULTS,
    CalibrationSpec,
    ControllerSpec,
    FsrSpec,
    HandPortSpec,
    HardwareSpec,
    Protocol,
    SafetySpec,
    SensorPortSpec,
)
from orchestrator.spec.defaults import merged
from orchestrator.spec.lsl import build_lsl  # the `lsl:` block (docs/lab-integration.md)
from orchestrator.spec.participant_info import InfoField, fields_from

if TYPE_CHECKING:
    from orchestrator.api import PhaseKind
    from orchestrator.protocol.registry import Registry


def _controller(name: str, c: dict[str, Any]) -> ControllerSpec:
    kind = c.get("type") or shorthand_type(c) or "preset"
    return ControllerSpec(name=name, type=kind, params={k: v for k, v in c.items() if k != "type"})


def _phase(ph: dict[str, Any], kind: PhaseKind) -> Any:
    v = merged(dict(kind.defaults), ph)
    v.setdefault("name", kind.name)
    v.pop("kind")
    return kind.build(v)


def _asked(phases: tuple[Any, ...], kinds: tuple[PhaseKind, ...],
           own: tuple[InfoField, ...]) -> tuple[InfoField, ...]:
    """The protocol's participant information, then what its phases' kinds ask for."""
    out = list(own)
    for spec, kind in zip(phases, kinds, strict=True):
        for f in kind.asks(spec):
            if f.id not in {g.id for g in out}:
                out.append(f)
    return tuple(out)


def build(data: dict[str, Any], path: Path, text: str, sha256: str, reg: Registry) -> Protocol:
    """The typed protocol; each phase's kind is resolved here, once, and carried."""
    hw = data.get("hardware") or {}
    cal = data.get("calibration") or {}
    hand = merged(CORE_DEFAULTS["hand"], hw.get("hand"))
    sens = merged(CORE_DEFAULTS["sensors"], hw.get("sensors"))
    fsr = merged(CORE_DEFAULTS["fsr"], cal.get("fsr"))
    calib = merged(CORE_DEFAULTS["calibration"], cal)
    safety = merged(CORE_DEFAULTS["safety"], data.get("safety"))
    ctrls = data.get("controllers", CORE_DEFAULTS["controllers"])
    kinds = tuple(reg.phase(ph["kind"]) for ph in data["phases"])
    phases = tuple(_phase(ph, kind) for ph, kind in zip(data["phases"], kinds, strict=True))
    return Protocol(
        name=data["name"],
        description=data.get("description", ""),
        path=path,
        text=text,
        sha256=sha256,
        hardware=HardwareSpec(
            hand=HandPortSpec(url=hand["url"], id=hand["id"], baudrate=hand["baudrate"],
                              timeout_s=float(hand["timeout_s"]), retries=hand["retries"]),
            sensors=SensorPortSpec(url=sens["url"], baudrate=sens["baudrate"],
                                   rate_hz=float(sens["rate_hz"]), channels=sens["channels"]),
        ),
        rate_hz=float(data.get("rate_hz", CORE_DEFAULTS["rate_hz"])),
        delay_s=float(data.get("delay_s", CORE_DEFAULTS["delay_s"])),
        calibration=CalibrationSpec(
            contact_threshold_n=float(calib["contact_threshold_n"]),
            fsr=FsrSpec(rm_ohm=float(fsr["rm_ohm"]), noise_counts=fsr["noise_counts"],
                        cubic=tuple(float(c) for c in fsr["cubic"])),  # type: ignore[arg-type]
            force_map=tuple(float(c) for c in calib["force_map"]),  # type: ignore[arg-type]
            q0_by_hand_size={int(k): v for k, v in calib["q0_by_hand_size"].items()},
        ),
        safety=SafetySpec(
            q_max=safety["q_max"], f_max_n=float(safety["f_max_n"]),
            rate_limit_ticks_per_s=float(safety["rate_limit_ticks_per_s"]),
            f_h_trip_n=float(safety["f_h_trip_n"]),
            current_trip_ma=float(safety["current_trip_ma"]),
            sensor_watchdog_s=float(safety["sensor_watchdog_s"]),
            # left out, never above the watchdog (checks.py refuses a larger one given)
            guardian_timeout_s=min(float(safety["guardian_timeout_s"]),
                                   float(safety["sensor_watchdog_s"])),
        ),
        controllers={n: _controller(n, c) for n, c in ctrls.items()},
        phases=phases,
        participant_info=_asked(phases, kinds, fields_from(data.get("participant_info"))),
        realtime=RealtimeSettings.from_mapping(data.get("realtime")),  # docs/rig-pc.md
        lsl=build_lsl(data.get("lsl")),  # docs/lab-integration.md
        kinds=kinds,
        registry=reg,
    )
