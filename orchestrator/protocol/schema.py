"""The JSON Schema of the protocol format, assembled from the core keys and every registered
phase kind's and controller type's fragment (``handshake schema`` prints it)."""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING, Any

from orchestrator.control.controllers import PRESETS
from orchestrator.control.realtime import SCHEMA as REALTIME_SCHEMA
from orchestrator.control.safety import HARD_BOUNDS
from orchestrator.spec.defaults import CORE_DEFAULTS
from orchestrator.spec.fragments import (
    CONTROLLER_NAME,
    NAME,
    YamlValidator,
    cubic,
    integer,
    number,
    obj,
    positive,
    tick,
)
from orchestrator.spec.lsl import LSL_SCHEMA  # the `lsl:` block (docs/lab-integration.md)
from orchestrator.spec.participant_info import SCHEMA as INFO_SCHEMA

if TYPE_CHECKING:
    from orchestrator.protocol.registry import Registry


def bounded(desc: str, default: float, bound: str) -> dict[str, Any]:
    """A positive limit no protocol may set above its hard bound; ``x-why`` says why."""
    top, why = HARD_BOUNDS[bound]
    return {**positive(desc, default), "maximum": top, "x-why": why}


def _phase_schema(kind: Any) -> dict[str, Any]:
    common = {
        "kind": {"const": kind.name},
        "name": {**NAME, "description": "unique phase name (default: the kind)"},
    }
    return obj({**common, **kind.properties()}, kind.title or kind.name,
               ("kind", *kind.required()))


def json_schema(reg: Registry | None = None) -> dict[str, Any]:
    """The JSON Schema (Draft 2020-12) of the protocol format, for editors and validation:
    the core keys, then every registered phase kind's and controller type's fragment
    (``reg`` left out: the installed plug-ins', for scripts)."""
    from orchestrator.protocol.registry import or_installed  # lazy: the registry imports the phases

    reg = or_installed(reg)
    d = CORE_DEFAULTS
    h, s, cal, fsr, saf = d["hand"], d["sensors"], d["calibration"], d["fsr"], d["safety"]
    phases = {k.name: _phase_schema(k) for k in reg.phases.values()}
    kinds = list(phases)
    phase_dispatch = {
        "type": "object",
        "required": ["kind"],
        "properties": {"kind": {"enum": kinds}},
        "allOf": [
            {"if": {"type": "object", "properties": {"kind": {"const": k}}, "required": ["kind"]},
             "then": {"$ref": f"#/$defs/{k}"}}
            for k in kinds
        ],
    }
    typed = {f"controller_{t.name}": obj(
        {"type": {"const": t.name}, **t.properties}, t.description, ("type", *t.required))
        for t in reg.controllers.values()}
    shorthand = obj(
        {
            "preset": {"enum": list(PRESETS)},
            "w": number("weight of F_h", minimum=0, maximum=1),
            "F_int": number("intrinsic force, N", minimum=0),
            "k": positive("P: ticks per newton"),
        },
        "one of: {preset}, {w, F_int}, {k}, or {type: NAME, ...} (handshake plugins)",
    )
    controller = {
        "type": "object",
        "description": shorthand["description"],
        "if": {"type": "object", "required": ["type"]},
        "then": {
            "properties": {"type": {"enum": list(reg.controllers)}},
            "allOf": [
                {"if": {"properties": {"type": {"const": t}}},
                 "then": {"$ref": f"#/$defs/{key}"}}
                for key, t in ((k, k.removeprefix("controller_")) for k in typed)
            ],
        },
        "else": shorthand,
    }
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://example.org/handshake/protocol.schema.json",
        "title": "handshake protocol",
        "type": "object",
        "additionalProperties": False,
        "required": ["name", "phases"],
        "properties": {
            "name": {**NAME, "description": "protocol name, used in session folder names"},
            "description": {"type": "string", "default": ""},
            "hardware": obj(
                {
                    "hand": obj(
                        {
                            "url": {"type": "string", "minLength": 1, "default": h["url"]},
                            "id": integer("device id", h["id"], minimum=1, maximum=128),
                            "baudrate": {"enum": [2_000_000, 460_800], "default": h["baudrate"]},
                            "timeout_s": positive("per request", h["timeout_s"]),
                            "retries": integer("per request", h["retries"], minimum=0, maximum=10),
                        },
                        "the SoftHand",
                    ),
                    "sensors": obj(
                        {
                            "url": {"type": "string", "minLength": 1, "default": s["url"]},
                            "baudrate": integer("bits/s", s["baudrate"], minimum=300),
                            "rate_hz": number("samples/s", s["rate_hz"], minimum=1, maximum=5000),
                            "channels": integer("analog channels streamed", s["channels"],
                                                 minimum=3, maximum=16),
                        },
                        "the FSR board",
                    ),
                },
                "where the devices are",
            ),
            "rate_hz": number("control loop rate", d["rate_hz"], minimum=1, maximum=5000),
            "delay_s": number("sensorimotor delay tau", d["delay_s"], minimum=0, maximum=5),
            "calibration": obj(
                {
                    "contact_threshold_n": positive("Contact when an FSR reads at least",
                                                     cal["contact_threshold_n"]),
                    "fsr": obj(
                        {
                            "rm_ohm": positive("divider resistor", fsr["rm_ohm"]),
                            "noise_counts": integer("counts read as 0", fsr["noise_counts"],
                                                     minimum=0, maximum=1022),
                            "cubic": cubic("gram-force sum -> F_h: a3, a2, a1", fsr["cubic"]),
                        },
                        "the FSR chain",
                    ),
                    "force_map": cubic("F_r [N] -> q_ref - q0 [ticks]: a3, a2, a1",
                                        cal["force_map"]),
                    "q0_by_hand_size": {
                        "type": "object",
                        "propertyNames": {"pattern": "^[1-9][0-9]?$"},
                        "additionalProperties": tick("q0 for this hand-size code"),
                        "minProperties": 1,
                        "default": {str(k): v for k, v in cal["q0_by_hand_size"].items()},
                    },
                },
                "calibration data",
            ),
            "safety": obj(
                {
                    "q_max": tick("closure ceiling", saf["q_max"]),
                    "f_max_n": bounded("participant force ceiling (below f_h_trip_n)",
                                       saf["f_max_n"], "f_h_trip_n"),
                    "rate_limit_ticks_per_s": bounded("q_ref slew limit",
                                                      saf["rate_limit_ticks_per_s"],
                                                      "rate_limit_ticks_per_s"),
                    "f_h_trip_n": bounded("open the hand above this F_h", saf["f_h_trip_n"],
                                          "f_h_trip_n"),
                    "current_trip_ma": bounded("open the hand above this current",
                                               saf["current_trip_ma"], "current_trip_ma"),
                    "sensor_watchdog_s": bounded("open the hand after sensor silence",
                                                 saf["sensor_watchdog_s"], "sensor_watchdog_s"),
                    "guardian_timeout_s": bounded(
                        "heartbeat silence after which the guardian process opens the hand "
                        "(at most sensor_watchdog_s)", saf["guardian_timeout_s"],
                        "guardian_timeout_s"),
                },
                "limits of the safety envelope",
            ),
            "controllers": {
                "type": "object",
                "propertyNames": CONTROLLER_NAME,
                "additionalProperties": {"$ref": "#/$defs/controller"},
                "minProperties": 1,
            },
            "phases": {"type": "array", "minItems": 1, "items": {"$ref": "#/$defs/phase"}},
            "participant_info": INFO_SCHEMA,
            "realtime": REALTIME_SCHEMA,  # orchestrator/control/realtime.py
            "lsl": LSL_SCHEMA,  # orchestrator/spec/lsl.py
        },
        "$defs": {"phase": phase_dispatch, "controller": controller, **typed, **phases},
    }




@lru_cache(maxsize=4)
def _validator_for(reg: Registry) -> Any:
    return YamlValidator(json_schema(reg))


def validator(reg: Registry) -> Any:
    """The validator of ``reg``'s schema (built once per registry)."""
    return _validator_for(reg)
