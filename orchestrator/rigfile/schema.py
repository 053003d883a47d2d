"""The JSON Schema of a rig profile (``rigs/*.yaml``): its devices, its calibration with each
fit's source, the safety bounds that may only tighten a protocol's, and the history of fits.

Each driver's settings and its sensor model are checked with what its device kind declares
(``HandKind.settings``, ``SensorKind.settings`` and ``.model_params``), so a bad setting is a
problem at its ``file:line:col`` before any port opens."""

from __future__ import annotations

from functools import lru_cache
from typing import Any

from orchestrator.spec.defaults import CORE_DEFAULTS
from orchestrator.spec.fragments import (
    NAME,
    YamlValidator,
    cubic,
    integer,
    number,
    obj,
    positive,
    tick,
)

SHA256 = {"type": "string", "pattern": "^[0-9a-f]{64}$", "description": "SHA-256, hex"}
DATE = {"type": "string", "pattern": "^[0-9]{4}-[0-9]{2}-[0-9]{2}([T ].*)?$",
        "description": "ISO date (YYYY-MM-DD), optionally with a time"}



def _inputs(what: str) -> dict[str, Any]:
    """One path (as written before lists were), or a list of paths each with its hash."""
    path = {"type": "string", "minLength": 1}
    item = {"type": "object", "properties": {"path": path, "sha256": SHA256},
            "required": ["path"], "additionalProperties": False}
    return {"description": f"the fit's {what}: one path, or a list of {{path, sha256}}",
            "anyOf": [path, {"type": "array", "minItems": 1, "items": item}]}


SOURCE = {
    "type": "object",
    "description": "where a fit came from: the fit file or the session, when, and its hash; "
                   "or a published reference",
    "properties": {
        "file": _inputs("input file"),
        "session": _inputs("session folder"),
        "reference": {"type": "string", "minLength": 1, "description": "a published value"},
        "date": DATE,
        "sha256": SHA256,
        "command": {"type": "string", "description": "the command that made the fit"},
        "points": integer("data points the fit used", minimum=0),
        "r2": number("coefficient of determination of the fit"),
    },
    "additionalProperties": False,
}


def _stray_hint() -> str:
    """A note on an entry point declared in a group nothing reads (``handshake.sensor``)."""
    from orchestrator.protocol.registry import stray_entry_points

    return "".join(f"; note: {line}" for line in stray_entry_points())


def _device(what: str, drivers: list[str]) -> dict[str, Any]:
    return obj({
        "driver": {"enum": drivers, "x-unknown": "driver", "x-hint": _stray_hint(),
                   "description": f"the {what}'s driver (`handshake plugins` lists them)"},
        "port": {"type": "string", "minLength": 1,
                 "description": "serial port or URL; prefer /dev/serial/by-id/... on a real "
                                "rig (stable across replugging)"},
        "settings": {"type": "object", "description": "the driver's settings"},
    }, f"the {what}", ("driver", "port"))


def _model(params: Any) -> dict[str, Any]:
    """A sensor kind's model parameters, with the fit's ``source:``."""
    from orchestrator.devices.settings import settings_schema

    schema: dict[str, Any] = dict(settings_schema(params, "the force sensor's model (raw "
                                                          "values -> newtons)"))
    return {**schema, "properties": {**dict(schema["properties"]), "source": SOURCE},
            "required": ["source"]}


def _fit(key: str, value: dict[str, Any], desc: str) -> dict[str, Any]:
    return obj({key: value, "source": SOURCE}, desc, (key, "source"))


def _when_driver(device: str, driver: str, then: dict[str, Any]) -> dict[str, Any]:
    return {"if": {"properties": {"devices": {"properties": {device: {
                "properties": {"driver": {"const": driver}}, "required": ["driver"]}},
                "required": [device]}}, "required": ["devices"]},
            "then": then}


def _settings_of(device: str, schema: dict[str, Any]) -> dict[str, Any]:
    return {"properties": {"devices": {"properties": {device: {"properties": {
        "settings": schema}}}}}}


@lru_cache(maxsize=1)
def rig_schema() -> dict[str, Any]:
    """The JSON Schema (Draft 2020-12) of a rig profile."""
    from orchestrator.devices import device_registry
    from orchestrator.devices.settings import settings_schema
    from orchestrator.protocol.schema import json_schema

    reg = device_registry()
    cal = CORE_DEFAULTS["calibration"]
    protocol_safety = json_schema()["properties"]["safety"]
    fits = {
        "contact_threshold_n": positive("Contact when the force reads at least",
                                        cal["contact_threshold_n"]),
        "sensor_model": {"type": "object", "required": ["source"],
                         "description": "the force sensor's model from raw values to newtons "
                                        "(for fsr_board: rm_ohm, noise_counts, cubic)"},
        "force_map": _fit("coefficients", cubic("F_r [N] -> q_ref - q0 [ticks]: a3, a2, a1",
                                                cal["force_map"]), "the force map (4.6)"),
        "q0_by_hand_size": _fit("table", {
            "type": "object", "propertyNames": {"pattern": "^[1-9][0-9]?$"},
            "additionalProperties": tick("q0 for this hand-size code"), "minProperties": 1,
        }, "q0 for each hand-size code"),
    }
    history_item = obj({
        "calibration": {"enum": ["sensor_model", "force_map", "q0_by_hand_size"]},
        "replaced": DATE,
        "fit": {"type": "object", "description": "the fit as it was, with its source"},
    }, "an earlier fit, as it was before it was replaced", ("calibration", "replaced", "fit"))
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://example.org/handshake/rig.schema.json",
        "title": "handshake rig profile",
        "type": "object",
        "additionalProperties": False,
        "required": ["name", "devices"],
        "properties": {
            "name": {**NAME, "description": "rig name, recorded in each session's manifest"},
            "description": {"type": "string"},
            "devices": obj({"hand": _device("hand", sorted(reg.hands)),
                            "sensors": _device("force sensor", sorted(reg.sensors))},
                           "the rig's devices", ("hand", "sensors")),
            "calibration": obj(fits, "the rig's calibration; each fit names its source"),
            "safety": {**protocol_safety,
                       "description": "bounds that may only tighten a protocol's safety:"},
            "history": {"type": "array", "items": history_item,
                        "description": "earlier fits, newest last"},
        },
        "allOf": [
            *(_when_driver("hand", name, _settings_of("hand", settings_schema(
                kind.settings, f"{name} settings"))) for name, kind in reg.hands.items()),
            *(_when_driver("sensors", name, {"properties": {
                "devices": {"properties": {"sensors": {"properties": {
                    "settings": settings_schema(kind.settings, f"{name} settings")}}}},
                "calibration": {"properties": {"sensor_model": _model(kind.model_params)}},
            }}) for name, kind in reg.sensors.items()),
        ],
    }




@lru_cache(maxsize=1)
def rig_validator() -> Any:
    return YamlValidator(rig_schema())
