"""The effective values of a run, in layers: protocol (the experiment) < rig (hardware and
calibration) < participant (q0, hand size) < command line (``--hand``, ``--sensors``,
``--seed``). Each value keeps the layer and the ``file:line`` it came from; the manifest
records them (``manifest["effective"]``).

Two exceptions to the order, both on purpose: a protocol that still carries ``hardware:`` or
``calibration:`` (written before rig profiles) overrides the rig for those values, and the run
reports it; and a safety bound is the tighter of the protocol's and the rig's (a rig may only
tighten, so a looser rig bound is refused: :func:`safety_problems`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.protocol.model import (
    CalibrationSpec,
    FsrSpec,
    HandPortSpec,
    HardwareSpec,
    Protocol,
    SafetySpec,
    SensorPortSpec,
)
from orchestrator.rigfile.profile import RigProfile
from orchestrator.spec.defaults import CORE_DEFAULTS
from orchestrator.spec.problems import Problem
from orchestrator.spec.yamldoc import Doc, Path_
from orchestrator.spec.yamlfile import analyse

LAYERS = ("default", "protocol", "rig", "participant", "command line")
DEFAULTS_AT = "orchestrator/spec/defaults.py"

# effective key -> (where a protocol gives it, where a rig gives it, the built-in default)
_HAND = ("id", "baudrate", "timeout_s", "retries")
_SENSORS = ("baudrate", "rate_hz", "channels")
_FSR = ("rm_ohm", "noise_counts", "cubic")
TABLE: dict[str, tuple[Path_ | None, Path_, Any]] = {
    "hardware.hand.driver": (None, ("devices", "hand", "driver"), "softhand"),
    "hardware.hand.port": (("hardware", "hand", "url"), ("devices", "hand", "port"),
                           CORE_DEFAULTS["hand"]["url"]),
    **{f"hardware.hand.{k}": (("hardware", "hand", k), ("devices", "hand", "settings", k),
                              CORE_DEFAULTS["hand"][k]) for k in _HAND},
    "hardware.sensors.driver": (None, ("devices", "sensors", "driver"), "fsr_board"),
    "hardware.sensors.port": (("hardware", "sensors", "url"), ("devices", "sensors", "port"),
                              CORE_DEFAULTS["sensors"]["url"]),
    **{f"hardware.sensors.{k}": (("hardware", "sensors", k),
                                 ("devices", "sensors", "settings", k),
                                 CORE_DEFAULTS["sensors"][k]) for k in _SENSORS},
    "calibration.contact_threshold_n": (("calibration", "contact_threshold_n"),
                                        ("calibration", "contact_threshold_n"),
                                        CORE_DEFAULTS["calibration"]["contact_threshold_n"]),
    **{f"calibration.sensor_model.{k}": (("calibration", "fsr", k),
                                         ("calibration", "sensor_model", k),
                                         CORE_DEFAULTS["fsr"][k]) for k in _FSR},
    "calibration.force_map": (("calibration", "force_map"),
                              ("calibration", "force_map", "coefficients"),
                              CORE_DEFAULTS["calibration"]["force_map"]),
    "calibration.q0_by_hand_size": (("calibration", "q0_by_hand_size"),
                                    ("calibration", "q0_by_hand_size", "table"),
                                    CORE_DEFAULTS["calibration"]["q0_by_hand_size"]),
}
SAFETY = tuple(f.name for f in dataclasses.fields(SafetySpec))
CLI_KEYS = {"--hand": "hardware.hand.port", "--sensors": "hardware.sensors.port"}


@dataclass(frozen=True, slots=True)
class Value:
    """One effective value, its layer (``LAYERS``) and where it came from (``file:line``,
    the option, or the participant's record)."""

    value: Any
    layer: str
    at: str

    def as_json(self) -> dict[str, Any]:
        return {"value": _json(self.value), "layer": self.layer, "at": self.at}


@dataclass(frozen=True)
class Layered:
    """The protocol with the effective hardware, calibration and safety, and each value's
    source. ``overrides``: the keys a protocol's own ``hardware:``/``calibration:`` set over
    the rig's (the run reports them)."""

    protocol: Protocol
    rig: RigProfile | None
    values: dict[str, Value]
    overrides: tuple[str, ...]

    def effective_json(self) -> dict[str, Any]:
        """``manifest["effective"]``: key -> {value, layer, at}."""
        return {k: v.as_json() for k, v in sorted(self.values.items())}

    def override_note(self) -> str | None:
        """The one line a run prints when its protocol overrides the rig, or None."""
        if not self.overrides:
            return None
        rig = self.rig.described if self.rig else "the rig profile"
        blocks = sorted({k.split(".", 1)[0] + ":" for k in self.overrides})
        first = self.values[self.overrides[0]].at
        return (f"note: the protocol carries {' and '.join(blocks)} (from {first}); its "
                f"{len(self.overrides)} value(s) override {rig}'s (manifest: effective, "
                "layer protocol); move them into the rig profile to use the rig's "
                "(docs/rig.md)")


def _json(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_json(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _json(x) for k, x in v.items()}
    return v


def given(protocol: Protocol) -> tuple[dict[str, Any], Doc | None]:
    """What the protocol file itself writes (no defaults), and its node tree for lines."""
    _problems, data, doc = analyse(protocol.text, str(protocol.path), lambda d, x: [], "")
    return data or {}, doc


def _get(data: Any, path: Path_) -> tuple[bool, Any]:
    for part in path:
        if not isinstance(data, dict) or part not in data:
            return False, None
        data = data[part]
    return True, data


def _at(doc: Doc | None, shown: str, path: Path_) -> str:
    return f"{shown}:{doc.locate(path, key=True)[0]}" if doc is not None else shown


def layered(protocol: Protocol, rig: RigProfile | None, *,
            cli: Mapping[str, Any] | None = None,
            participant: Mapping[str, Value] | None = None) -> Layered:
    """The effective values of ``protocol`` on ``rig`` (None: the protocol alone, as a
    session made before rig profiles resumes), with ``cli`` (option -> value, e.g.
    ``{"--hand": "/dev/ttyUSB0"}``; None values are ignored) and the ``participant``'s own
    values (q0, hand size) on top."""
    data, doc = given(protocol)
    shown = str(protocol.path)
    values: dict[str, Value] = {}
    overrides: list[str] = []
    for key, (p_path, r_path, default) in TABLE.items():
        found, v = _get(data, p_path) if p_path else (False, None)
        in_rig, r = _get(rig.data, r_path) if rig is not None else (False, None)
        if found and p_path is not None:
            values[key] = Value(v, "protocol", _at(doc, shown, p_path))
            if rig is not None:  # a protocol written before rig profiles: said, never silent
                overrides.append(key)
        elif in_rig and rig is not None:
            values[key] = Value(r, "rig", rig.at(r_path))
        else:
            values[key] = Value(default, "default", DEFAULTS_AT)
    if rig is not None:  # provenance of the hand driver's own settings (e.g. direction)
        own = _get(rig.data, ("devices", "hand", "settings"))[1] or {}
        for k, r in own.items() if isinstance(own, dict) else ():
            if k not in _HAND:
                values[f"hardware.hand.{k}"] = Value(r, "rig",
                                                     rig.at(("devices", "hand", "settings", k)))
    _sensor_model(values, rig)
    values.update(_safety(protocol, rig, data, doc))
    for option, value in (cli or {}).items():
        if value is not None:
            values[CLI_KEYS.get(option, option.lstrip("-"))] = Value(value, "command line",
                                                                      option)
    values.update(participant or {})
    return Layered(_apply(protocol, values, rig), rig, values, tuple(overrides))


def _sensor_model(values: dict[str, Value], rig: RigProfile | None) -> None:
    """The rig's settings and sensor model keys beyond the built-in drivers' (another kind's);
    a built-in default the rig's driver does not take is no effective value of the run."""
    if rig is None:
        return
    model = rig.calibration.get("sensor_model") or {}
    for k, v in model.items():
        if k != "source" and f"calibration.sensor_model.{k}" not in values:
            values[f"calibration.sensor_model.{k}"] = Value(
                v, "rig", rig.at(("calibration", "sensor_model", k)))
    if rig.sensors.driver != "fsr_board":
        for k in _FSR:
            if values[f"calibration.sensor_model.{k}"].layer == "default":
                del values[f"calibration.sensor_model.{k}"]
    for device, keys in _SETTINGS_OF.items():  # a default the rig's driver does not take
        for k, v in getattr(rig, device).settings.items():  # settings of another kind's
            values.setdefault(f"hardware.{device}.{k}", Value(
                v, "rig", rig.at(("devices", device, "settings", k))))
        driver = getattr(rig, device).driver
        declared = _declared(device, driver)
        for k in keys:
            if declared is not None and k not in declared and (
                    values[f"hardware.{device}.{k}"].layer == "default"):
                del values[f"hardware.{device}.{k}"]
        for prefix, params in ((f"hardware.{device}", declared or {}),
                               ("calibration.sensor_model",
                                _declared(device, driver, "model_params") or {})):
            for name, default in params.items():  # what the run uses when the rig is silent
                values.setdefault(f"{prefix}.{name}", Value(
                    list(default) if isinstance(default, tuple) else default, "default",
                    f"the {driver} driver's declared default"))


def _declared(device: str, driver: str, field: str = "settings") -> dict[str, Any] | None:
    """The settings (or ``model_params``) the driver's kind declares, name -> default (None
    when it is not installed)."""
    from orchestrator.devices import device_registry

    reg = device_registry()
    kind = (reg.hands if device == "hand" else reg.sensors).get(driver)
    if kind is None:
        return None
    return {p.name: p.default for p in getattr(kind, field, ()) if p.name}


def _safety(protocol: Protocol, rig: RigProfile | None, data: dict[str, Any],
            doc: Doc | None) -> dict[str, Value]:
    out: dict[str, Value] = {}
    bounds = rig.safety if rig is not None else {}
    for name in SAFETY:
        mine = getattr(protocol.safety, name)
        found, _ = _get(data, ("safety", name))
        base = (Value(mine, "protocol", _at(doc, str(protocol.path), ("safety", name)))
                if found else Value(mine, "default", DEFAULTS_AT))
        tighter = name in bounds and rig is not None and bounds[name] < mine
        out[f"safety.{name}"] = (Value(bounds[name], "rig", rig.at(("safety", name)))
                                 if tighter and rig is not None else base)
    return out


def safety_problems(protocol: Protocol, rig: RigProfile) -> list[Problem]:
    """A rig bound looser than the protocol's (refused: a rig may only tighten), and a force
    ceiling the rig's tighter trip would put at or above the trip, at the rig's line."""
    out: list[Problem] = []
    for name, bound in rig.safety.items():
        mine = getattr(protocol.safety, name)
        if bound > mine:
            line, col = rig.doc.locate(("safety", name))
            out.append(Problem(rig.shown, line, col, f"safety.{name} {bound:g} is looser than "
                               f"the protocol's {mine:g} ({protocol.path}); allowed: at most "
                               f"{mine:g} (a rig profile may only tighten a protocol's safety)"))
    f_max = min(protocol.safety.f_max_n, rig.safety.get("f_max_n", protocol.safety.f_max_n))
    trip = rig.safety.get("f_h_trip_n")
    if trip is not None and trip <= f_max and trip <= protocol.safety.f_h_trip_n:
        line, col = rig.doc.locate(("safety", "f_h_trip_n"))
        out.append(Problem(rig.shown, line, col, f"safety.f_h_trip_n {trip:g} N is not above "
                           f"the force ceiling f_max_n {f_max:g} N; allowed: a trip above the "
                           "ceiling (the ceiling must act first), or a lower f_max_n here too"))
    return out


def _apply(protocol: Protocol, values: Mapping[str, Value], rig: RigProfile | None
           ) -> Protocol:
    """``protocol`` with the effective hardware, calibration and safety."""
    v = {**{f"hardware.{d}.{k}": CORE_DEFAULTS[d][k] for d, keys in _SETTINGS_OF.items()
            for k in keys}, **{k: x.value for k, x in values.items()}}
    fsr = CORE_DEFAULTS["fsr"]  # a rig whose sensor is not an FSR board: the model unused
    hw = HardwareSpec(
        hand=HandPortSpec(url=v["hardware.hand.port"], id=int(v["hardware.hand.id"]),
                          baudrate=int(v["hardware.hand.baudrate"]),
                          timeout_s=float(v["hardware.hand.timeout_s"]),
                          retries=int(v["hardware.hand.retries"])),
        sensors=SensorPortSpec(url=v["hardware.sensors.port"],
                               baudrate=int(v["hardware.sensors.baudrate"]),
                               rate_hz=float(v["hardware.sensors.rate_hz"]),
                               channels=int(v["hardware.sensors.channels"])))
    cal = CalibrationSpec(
        contact_threshold_n=float(v["calibration.contact_threshold_n"]),
        fsr=FsrSpec(rm_ohm=float(v.get("calibration.sensor_model.rm_ohm", fsr["rm_ohm"])),
                    noise_counts=int(v.get("calibration.sensor_model.noise_counts",
                                           fsr["noise_counts"])),
                    cubic=_three(v.get("calibration.sensor_model.cubic", fsr["cubic"]))),
        force_map=_three(v["calibration.force_map"]),
        q0_by_hand_size={int(k): int(q) for k, q in v["calibration.q0_by_hand_size"].items()})
    s = {name: v[f"safety.{name}"] for name in SAFETY}
    s["guardian_timeout_s"] = min(s["guardian_timeout_s"], s["sensor_watchdog_s"])
    safety = SafetySpec(q_max=int(s.pop("q_max")), **{k: float(x) for k, x in s.items()})
    return dataclasses.replace(protocol, hardware=hw, calibration=cal, safety=safety,
                               devices=_devices(values, rig))


_SETTINGS_OF = {"hand": _HAND, "sensors": _SENSORS}


def _settings(values: Mapping[str, Value], rig: RigProfile | None, device: str
              ) -> dict[str, Any]:
    """A device's driver settings: the rig's as written, with what a protocol's own
    ``hardware:`` sets on top; the kind's declared defaults fill in the rest (without a
    rig, every value the protocol model holds)."""
    out = dict(getattr(rig, device).settings) if rig is not None else {}
    for k in _SETTINGS_OF[device]:
        v = values.get(f"hardware.{device}.{k}", Value(None, "default", ""))
        if rig is None or v.layer in ("protocol", "command line"):
            out[k] = v.value
    return out


def _devices(values: Mapping[str, Value], rig: RigProfile | None) -> Any:
    from orchestrator.devices.chosen import RigDevices

    model = dict((rig.calibration.get("sensor_model") or {}) if rig is not None else {})
    model.pop("source", None)
    for k in _FSR:  # the FSR chain's keys, when the rig or a protocol's calibration: gives them
        v = values.get(f"calibration.sensor_model.{k}", Value(None, "default", ""))
        if rig is None or v.layer in ("protocol", "rig"):
            model[k] = list(v.value) if isinstance(v.value, list | tuple) else v.value
    return RigDevices(
        hand_kind=values["hardware.hand.driver"].value,
        hand_url=values["hardware.hand.port"].value,
        hand_settings=_settings(values, rig, "hand"),
        sensor_kind=values["hardware.sensors.driver"].value,
        sensor_url=values["hardware.sensors.port"].value,
        sensor_settings=_settings(values, rig, "sensors"), sensor_model=model,
        contact_threshold_n=float(values["calibration.contact_threshold_n"].value))


def _three(c: Any) -> tuple[float, float, float]:
    a3, a2, a1 = (float(x) for x in c)
    return a3, a2, a1


def participant_values(q0: int | None, q0_file: Path | None,
                       info: Mapping[str, Any]) -> dict[str, Value]:
    """The participant layer: a stored q0 (from its file) and their information (hand size,
    ...) as given on the command line, asked, or simulated."""
    out = {f"participant.{k}": Value(x, "participant", "participant_info")
           for k, x in info.items()}
    if q0 is not None:
        out["q0"] = Value(int(q0), "participant", str(q0_file) if q0_file else "stored q0")
    return out
