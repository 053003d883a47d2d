"""Protocols as data: a YAML file -> a validated, typed, frozen :class:`Protocol`.

Validation happens before any port opens and reports *every* problem, one line each, as
``file:line:col: what is wrong; what is allowed`` (1-based positions from ``yaml.compose``
node marks). Three layers, each catching what the next cannot see:

1. YAML itself: syntax, tabs, duplicate keys (PyYAML silently keeps the last), alias cycles;
2. the JSON Schema (Draft 2020-12, :func:`json_schema`): unknown keys, types, ranges;
3. semantic checks a schema cannot express: undefined controllers, levels above
   ``safety.q_max``, seeds reproducibility needs, calibration curves that are not increasing.

Nothing here touches hardware: the loader never imports ``serial``.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from jsonschema import Draft202012Validator, validators
from jsonschema.exceptions import ValidationError

from hardware.fsr.model import OriginCubic

Q_CEILING = 19000  # the SoftHand's default closure limit (parameter 11); never exceeded

# --------------------------------------------------------------------------------------------
# Thesis defaults (SPEC §3). One place: the schema advertises them, the builder applies them.
# --------------------------------------------------------------------------------------------

PRESETS: dict[str, tuple[float, float] | None] = {
    "P": None,  # q_ref = k * F_h: no force map, no F_int
    "C1": (1.0, 0.0),  # robot follower
    "C2": (0.0, 17.4),  # low open loop
    "C3": (0.0, 34.2),  # high open loop
    "C4": (0.5, 17.4),  # combined low
    "C5": (0.5, 34.2),  # combined high
}

THESIS_QUESTIONS: list[dict[str, str]] = [
    {"id": "Q1", "text": "Quality of the handshake", "low": "very poor", "high": "very good"},
    {
        "id": "Q2",
        "text": "Human-likeness of the handshake",
        "low": "very robot-like",
        "high": "very human-like",
    },
    {
        "id": "Q3",
        "text": "Responsiveness of the robot",
        "low": "not responsive at all",
        "high": "very responsive",
    },
    {
        "id": "Q4",
        "text": "Who was the leader",
        "low": "I was the leader",
        "high": "the robot was the leader",
    },
    {
        "id": "Q5",
        "text": "Personality of the robot",
        "low": "shy, hesitant, introvert",
        "high": "confident, secure, extrovert",
    },
]

DEFAULTS: dict[str, Any] = {
    "description": "",
    "hand": {"url": "qbsim://rig", "id": 1, "baudrate": 2_000_000, "timeout_s": 0.05, "retries": 2},
    "sensors": {"url": "fsrsim://rig", "baudrate": 115200, "rate_hz": 100, "channels": 3},
    "rate_hz": 100,
    "delay_s": 0.12,
    "calibration": {
        "contact_threshold_n": 0.1,
        "force_map": [0.02, -2.86, 157.2],
        "q0_by_hand_size": {1: 8500, 2: 9000, 3: 10000, 4: 11000, 5: 12000},
    },
    "fsr": {"rm_ohm": 3300.0, "noise_counts": 3, "cubic": [2.86e-9, -1.85e-5, 0.049]},
    "safety": {
        "q_max": Q_CEILING,
        "f_max_n": 40.0,
        "rate_limit_ticks_per_s": 40000.0,
        "f_h_trip_n": 80.0,
        "current_trip_ma": 740.0,
        "sensor_watchdog_s": 0.25,
    },
    "controllers": {name: {"preset": name} for name in PRESETS},
    "calibrate_q0": {
        "mode": "manual",
        "coarse_step": 500,
        "fine_step": 100,
        "auto_speed_ticks_per_s": 1000.0,
        "start_q": 0,
        "q_limit": 15000,
        "hand_size": None,
    },
    "step": {"levels": [8000, 15000], "hold_s": 3.0, "repeats": 5, "rest_s": 1.0},
    "pseudorandom": {
        "count": 44,
        "q_min": 4000,
        "q_max": 17000,
        "hold_s": 3.0,
        "repeats": 5,
        "rest_s": 1.0,
    },
    "delay_preference": {
        "controller": "C1",
        "min_s": 0.0,
        "max_s": 0.5,
        "step_s": 0.01,
        "start_s": 0.0,
        "max_duration_s": 300.0,
    },
    "fsr_calibration": {"runs": 6, "duration_s": 20.0},
    "load_cell": {"channel": 3, "file": None, "newton_per_count": None, "column": "load_cell_N"},
    "user_study": {
        "controllers": ["C1", "C2", "C3", "C4", "C5"],
        "repetitions": 3,
        "order": "blocks",
        "seed": None,
        "max_trial_s": 120.0,
        "max_handshakes": 30,
        "questions": THESIS_QUESTIONS,
        "scale": 7,
    },
}

PHASE_KINDS = (
    "calibrate_q0",
    "step",
    "pseudorandom",
    "delay_preference",
    "fsr_calibration",
    "user_study",
)

# --------------------------------------------------------------------------------------------
# The typed result
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Problem:
    """One thing wrong with a protocol file, at a 1-based line and column."""

    file: str
    line: int
    col: int
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}: {self.message}"


class ProtocolError(ValueError):
    """A protocol file is not valid; ``problems`` lists every problem found."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))


@dataclass(frozen=True, slots=True)
class HandPortSpec:
    """Where the SoftHand is and how to talk to it."""

    url: str
    id: int
    baudrate: int
    timeout_s: float
    retries: int


@dataclass(frozen=True, slots=True)
class SensorPortSpec:
    """Where the FSR board is; ``channels`` counts the analog channels it streams."""

    url: str
    baudrate: int
    rate_hz: float
    channels: int


@dataclass(frozen=True, slots=True)
class HardwareSpec:
    hand: HandPortSpec
    sensors: SensorPortSpec


@dataclass(frozen=True, slots=True)
class FsrSpec:
    """Per-sensor chain (divider RM, noise floor) and the cubic gram-force sum -> F_h (2.6)."""

    rm_ohm: float
    noise_counts: int
    cubic: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class CalibrationSpec:
    """Calibration data: contact threshold, FSR chain, force map (4.6) and q0 per hand size."""

    contact_threshold_n: float
    fsr: FsrSpec
    force_map: tuple[float, float, float]  # F_r [N] -> q_ref - q0 [ticks]; a3, a2, a1
    q0_by_hand_size: dict[int, int]


@dataclass(frozen=True, slots=True)
class SafetySpec:
    """Limits the safety envelope enforces on every command."""

    q_max: int
    f_max_n: float
    rate_limit_ticks_per_s: float
    f_h_trip_n: float
    current_trip_ma: float
    sensor_watchdog_s: float


@dataclass(frozen=True, slots=True)
class ControllerSpec:
    """Exactly one shape is set: ``preset`` (P, C1..C5; the numbers live in
    ``orchestrator.control.controllers.PRESETS``), or custom ``w`` and ``F_int``
    (``F_r = w*F_h + (1-w)*F_int``), or custom ``k`` (``q_ref = k*F_h``); the rest are None.
    """

    name: str
    preset: str | None
    w: float | None
    F_int: float | None  # noqa: N815 - the thesis's name
    k: float | None


@dataclass(frozen=True, slots=True)
class CalibrateQ0Spec:
    """Find q0: jog (manual), close slowly until contact (auto), or look up a hand size."""

    name: str
    mode: Literal["manual", "auto", "hand_size"]
    coarse_step: int
    fine_step: int
    auto_speed_ticks_per_s: float
    start_q: int
    q_limit: int
    hand_size: int | None  # hand_size mode: None -> the operator types the code at run time
    kind: Literal["calibrate_q0"] = "calibrate_q0"


@dataclass(frozen=True, slots=True)
class StepSpec:
    """Each repeat: q_ref = levels[0] for hold_s, levels[1] for hold_s, ...; 0 for rest_s
    before and after."""

    name: str
    levels: tuple[int, ...]
    hold_s: float
    repeats: int
    rest_s: float
    kind: Literal["step"] = "step"


@dataclass(frozen=True, slots=True)
class PseudorandomSpec:
    """``count`` distinct levels in [q_min, q_max], order fixed by ``seed`` for everybody."""

    name: str
    count: int
    q_min: int
    q_max: int
    hold_s: float
    repeats: int
    seed: int
    rest_s: float
    kind: Literal["pseudorandom"] = "pseudorandom"


@dataclass(frozen=True, slots=True)
class DelayPreferenceSpec:
    """The participant moves the delay live in [min_s, max_s] while ``controller`` runs."""

    name: str
    controller: str
    min_s: float
    max_s: float
    step_s: float
    start_s: float
    max_duration_s: float
    kind: Literal["delay_preference"] = "delay_preference"


@dataclass(frozen=True, slots=True)
class LoadCellSpec:
    """The load cell: a board channel (0-based; 0..2 are the FSRs) or a column of a file."""

    channel: int | None
    file: str | None
    newton_per_count: float  # counts (channel) or file units -> N
    column: str


@dataclass(frozen=True, slots=True)
class FsrCalibrationSpec:
    name: str
    runs: int
    duration_s: float
    load_cell: LoadCellSpec
    kind: Literal["fsr_calibration"] = "fsr_calibration"


@dataclass(frozen=True, slots=True)
class Question:
    """One Likert item: ``low``/``high`` label the ends of the 1..scale range."""

    id: str
    text: str
    low: str
    high: str


@dataclass(frozen=True, slots=True)
class UserStudySpec:
    """Controllers x repetitions trials, then the questions after each trial."""

    name: str
    controllers: tuple[str, ...]
    repetitions: int
    order: Literal["blocks", "shuffled", "fixed"]
    seed: int | None  # base seed; per participant see schedule.participant_seed
    max_trial_s: float
    max_handshakes: int
    questions: tuple[Question, ...]
    scale: int
    kind: Literal["user_study"] = "user_study"


PhaseSpec = (
    CalibrateQ0Spec
    | StepSpec
    | PseudorandomSpec
    | DelayPreferenceSpec
    | FsrCalibrationSpec
    | UserStudySpec
)


@dataclass(frozen=True, slots=True)
class Protocol:
    """A validated protocol file, with its exact text and hash for the session manifest."""

    name: str
    description: str
    path: Path
    text: str
    sha256: str
    hardware: HardwareSpec
    rate_hz: float
    delay_s: float
    calibration: CalibrationSpec
    safety: SafetySpec
    controllers: dict[str, ControllerSpec]
    phases: tuple[PhaseSpec, ...]

    def phase(self, name: str) -> PhaseSpec:
        """The phase called ``name`` (KeyError if none)."""
        for p in self.phases:
            if p.name == name:
                return p
        raise KeyError(name)


# --------------------------------------------------------------------------------------------
# The JSON Schema
# --------------------------------------------------------------------------------------------


def _number(desc: str, default: Any = None, **limits: float) -> dict[str, Any]:
    s: dict[str, Any] = {"type": "number", "description": desc, **limits}
    if default is not None:
        s["default"] = default
    return s


def _integer(desc: str, default: Any = None, **limits: int) -> dict[str, Any]:
    s: dict[str, Any] = {"type": "integer", "description": desc, **limits}
    if default is not None:
        s["default"] = default
    return s


def _object(props: dict[str, Any], desc: str, required: tuple[str, ...] = ()) -> dict[str, Any]:
    s: dict[str, Any] = {
        "type": "object",
        "description": desc,
        "properties": props,
        "additionalProperties": False,
    }
    if required:
        s["required"] = list(required)
    return s


def _tick(desc: str, default: int | None = None) -> dict[str, Any]:
    return _integer(desc, default, minimum=0, maximum=Q_CEILING)


def _positive(desc: str, default: Any = None) -> dict[str, Any]:
    return _number(desc, default, exclusiveMinimum=0)


def _cubic(desc: str, default: list[float]) -> dict[str, Any]:
    return {
        "type": "array",
        "description": desc,
        "items": {"type": "number"},
        "minItems": 3,
        "maxItems": 3,
        "default": default,
    }


_NAME = {"type": "string", "pattern": "^[a-z0-9_-]{1,64}$"}
_CONTROLLER_NAME = {"type": "string", "pattern": "^[A-Za-z][A-Za-z0-9_]{0,31}$"}


def _phase_schemas() -> dict[str, dict[str, Any]]:
    d = DEFAULTS

    def phase(kind: str, props: dict[str, Any], desc: str, req: tuple[str, ...] = ()) -> dict:
        common = {
            "kind": {"const": kind},
            "name": {**_NAME, "description": "unique phase name (default: the kind)"},
        }
        return _object({**common, **props}, desc, ("kind", *req))

    c, st, pr = d["calibrate_q0"], d["step"], d["pseudorandom"]
    dp, fc, us, lc = d["delay_preference"], d["fsr_calibration"], d["user_study"], d["load_cell"]
    return {
        "calibrate_q0": phase(
            "calibrate_q0",
            {
                "mode": {"enum": ["manual", "auto", "hand_size"], "default": c["mode"]},
                "coarse_step": _integer("jog step, ticks", c["coarse_step"], minimum=1,
                                        maximum=Q_CEILING),
                "fine_step": _integer("fine jog step, ticks", c["fine_step"], minimum=1,
                                      maximum=Q_CEILING),
                "auto_speed_ticks_per_s": _positive("auto: closing speed",
                                                    c["auto_speed_ticks_per_s"]),
                "start_q": _tick("closure to start from", c["start_q"]),
                "q_limit": _tick("never close beyond this while searching", c["q_limit"]),
                "hand_size": {"type": ["integer", "null"], "minimum": 1,
                              "description": "hand_size mode: the code (null: ask)"},
            },
            "q0 calibration (6.1)",
        ),
        "step": phase(
            "step",
            {
                "levels": {"type": "array", "items": _tick("q_ref level"), "minItems": 1,
                           "default": st["levels"]},
                "hold_s": _positive("seconds per level", st["hold_s"]),
                "repeats": _integer("trials", st["repeats"], minimum=1, maximum=1000),
                "rest_s": _number("q_ref = 0 before and after", st["rest_s"], minimum=0),
            },
            "step trial (4.2)",
        ),
        "pseudorandom": phase(
            "pseudorandom",
            {
                "count": _integer("distinct levels", pr["count"], minimum=1, maximum=Q_CEILING + 1),
                "q_min": _tick("lowest admissible level", pr["q_min"]),
                "q_max": _tick("highest admissible level", pr["q_max"]),
                "hold_s": _positive("seconds per level", pr["hold_s"]),
                "repeats": _integer("trials", pr["repeats"], minimum=1, maximum=1000),
                "seed": {"type": "integer", "minimum": 0,
                         "description": "fixes the order; the same for every participant"},
                "rest_s": _number("q_ref = 0 before and after", pr["rest_s"], minimum=0),
            },
            "pseudorandom trial (4.3)",
        ),
        "delay_preference": phase(
            "delay_preference",
            {
                "controller": {**_CONTROLLER_NAME, "default": dp["controller"]},
                "min_s": _number("lowest delay", dp["min_s"], minimum=0, maximum=5),
                "max_s": _number("highest delay", dp["max_s"], minimum=0, maximum=5),
                "step_s": _positive("one key press moves the delay by", dp["step_s"]),
                "start_s": _number("delay at start", dp["start_s"], minimum=0, maximum=5),
                "max_duration_s": _positive("time limit", dp["max_duration_s"]),
            },
            "delay preference (4.3.3)",
        ),
        "fsr_calibration": phase(
            "fsr_calibration",
            {
                "runs": _integer("recordings", fc["runs"], minimum=1, maximum=1000),
                "duration_s": _positive("seconds per run", fc["duration_s"]),
                "load_cell": _object(
                    {
                        "channel": {"type": ["integer", "null"], "minimum": 0, "maximum": 15,
                                    "default": lc["channel"]},
                        "file": {"type": ["string", "null"], "minLength": 1},
                        "newton_per_count": _positive("counts or file units -> N"),
                        "column": {"type": "string", "minLength": 1, "default": lc["column"]},
                    },
                    "the reference force: a board channel or a column of a CSV file",
                ),
            },
            "FSR calibration (2.2.1)",
        ),
        "user_study": phase(
            "user_study",
            {
                "controllers": {"type": "array", "items": _CONTROLLER_NAME, "minItems": 1,
                                "default": us["controllers"]},
                "repetitions": _integer("times each controller", us["repetitions"], minimum=1,
                                        maximum=100),
                "order": {"enum": ["blocks", "shuffled", "fixed"], "default": us["order"]},
                "seed": {"type": ["integer", "null"], "minimum": 0,
                         "description": "base seed; null: derived from the participant id"},
                "max_trial_s": _positive("a trial ends at the latest after", us["max_trial_s"]),
                "max_handshakes": _integer("or after this many handshakes", us["max_handshakes"],
                                           minimum=1),
                "questions": {
                    "type": "array",
                    "minItems": 1,
                    "default": us["questions"],
                    "items": _object(
                        {k: {"type": "string", "minLength": 1} for k in ("id", "text", "low",
                                                                         "high")},
                        "a Likert item",
                        ("id", "text", "low", "high"),
                    ),
                },
                "scale": _integer("answers 1..scale", us["scale"], minimum=2, maximum=11),
            },
            "user study (ch. 6)",
        ),
    }


def json_schema() -> dict:
    """The JSON Schema (Draft 2020-12) of the protocol format, for editors and validation."""
    d = DEFAULTS
    h, s, cal, fsr, saf = d["hand"], d["sensors"], d["calibration"], d["fsr"], d["safety"]
    phases = _phase_schemas()
    phase_dispatch = {
        "type": "object",
        "required": ["kind"],
        "properties": {"kind": {"enum": list(PHASE_KINDS)}},
        "allOf": [
            {"if": {"type": "object", "properties": {"kind": {"const": k}}, "required": ["kind"]},
             "then": {"$ref": f"#/$defs/{k}"}}
            for k in PHASE_KINDS
        ],
    }
    controller = _object(
        {
            "preset": {"enum": list(PRESETS)},
            "w": _number("weight of F_h", minimum=0, maximum=1),
            "F_int": _number("intrinsic force, N", minimum=0),
            "k": _positive("P: ticks per newton"),
        },
        "one of: {preset}, {w, F_int}, {k}",
    )
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://example.org/handshake/protocol.schema.json",
        "title": "handshake protocol",
        "type": "object",
        "additionalProperties": False,
        "required": ["name", "phases"],
        "properties": {
            "name": {**_NAME, "description": "protocol name, used in session folder names"},
            "description": {"type": "string", "default": ""},
            "hardware": _object(
                {
                    "hand": _object(
                        {
                            "url": {"type": "string", "minLength": 1, "default": h["url"]},
                            "id": _integer("device id", h["id"], minimum=1, maximum=128),
                            "baudrate": {"enum": [2_000_000, 460_800], "default": h["baudrate"]},
                            "timeout_s": _positive("per request", h["timeout_s"]),
                            "retries": _integer("per request", h["retries"], minimum=0, maximum=10),
                        },
                        "the SoftHand",
                    ),
                    "sensors": _object(
                        {
                            "url": {"type": "string", "minLength": 1, "default": s["url"]},
                            "baudrate": _integer("bits/s", s["baudrate"], minimum=300),
                            "rate_hz": _number("samples/s", s["rate_hz"], minimum=1, maximum=5000),
                            "channels": _integer("analog channels streamed", s["channels"],
                                                 minimum=3, maximum=16),
                        },
                        "the FSR board",
                    ),
                },
                "where the devices are",
            ),
            "rate_hz": _number("control loop rate", d["rate_hz"], minimum=1, maximum=5000),
            "delay_s": _number("sensorimotor delay tau", d["delay_s"], minimum=0, maximum=5),
            "calibration": _object(
                {
                    "contact_threshold_n": _positive("Contact when an FSR reads at least",
                                                     cal["contact_threshold_n"]),
                    "fsr": _object(
                        {
                            "rm_ohm": _positive("divider resistor", fsr["rm_ohm"]),
                            "noise_counts": _integer("counts read as 0", fsr["noise_counts"],
                                                     minimum=0, maximum=1022),
                            "cubic": _cubic("gram-force sum -> F_h: a3, a2, a1", fsr["cubic"]),
                        },
                        "the FSR chain",
                    ),
                    "force_map": _cubic("F_r [N] -> q_ref - q0 [ticks]: a3, a2, a1",
                                        cal["force_map"]),
                    "q0_by_hand_size": {
                        "type": "object",
                        "propertyNames": {"pattern": "^[1-9][0-9]?$"},
                        "additionalProperties": _tick("q0 for this hand-size code"),
                        "minProperties": 1,
                        "default": {str(k): v for k, v in cal["q0_by_hand_size"].items()},
                    },
                },
                "calibration data",
            ),
            "safety": _object(
                {
                    "q_max": _tick("closure ceiling", saf["q_max"]),
                    "f_max_n": _positive("participant force ceiling", saf["f_max_n"]),
                    "rate_limit_ticks_per_s": _positive("q_ref slew limit",
                                                        saf["rate_limit_ticks_per_s"]),
                    "f_h_trip_n": _positive("open the hand above this F_h", saf["f_h_trip_n"]),
                    "current_trip_ma": _positive("open the hand above this current",
                                                 saf["current_trip_ma"]),
                    "sensor_watchdog_s": _positive("open the hand after sensor silence",
                                                   saf["sensor_watchdog_s"]),
                },
                "limits of the safety envelope",
            ),
            "controllers": {
                "type": "object",
                "propertyNames": _CONTROLLER_NAME,
                "additionalProperties": {"$ref": "#/$defs/controller"},
                "minProperties": 1,
            },
            "phases": {"type": "array", "minItems": 1, "items": {"$ref": "#/$defs/phase"}},
        },
        "$defs": {"phase": phase_dispatch, "controller": controller, **phases},
    }


def _is_number(_checker: Any, x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _is_integer(_checker: Any, x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


_Validator = validators.extend(
    Draft202012Validator,
    type_checker=Draft202012Validator.TYPE_CHECKER.redefine_many(
        {"number": _is_number, "integer": _is_integer}
    ),
)
_VALIDATOR = _Validator(json_schema())

# --------------------------------------------------------------------------------------------
# YAML layer: compose, marks, duplicates, cycles
# --------------------------------------------------------------------------------------------

Path_ = tuple[str | int, ...]


def _label(path: Path_) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "the document"


def _show(x: Any) -> str:
    """A value as the operator would recognise it, with its kind."""
    kinds = {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
             list: "a list", dict: "a mapping", type(None): "empty"}
    kind = kinds.get(type(x), f"a {type(x).__name__}")
    if isinstance(x, list | dict):
        return kind
    if x is None:
        return "empty (null)"
    text = repr(x)
    return f"{kind} ({text[:40]}{'...' if len(text) > 40 else ''})"


def _key_of(node: yaml.Node) -> str | None:
    """The normalised (stringified) key a key node constructs to; None if not a scalar."""
    if not isinstance(node, yaml.ScalarNode):
        return None
    try:
        # a throwaway constructor: SafeConstructor caches every node it builds
        return str(yaml.constructor.SafeConstructor().construct_object(node))
    except Exception:  # e.g. an int beyond Python's digit limit; the constructor reports it
        return node.value


class _Doc:
    """The composed node tree of one file, and 1-based positions for data paths."""

    def __init__(self, filename: str, root: yaml.Node) -> None:
        self.filename = filename
        self.root = root

    def locate(self, path: Path_, *, key: bool = False) -> tuple[int, int]:
        """Line and column of the value at ``path`` (of its key with ``key=True``); the
        deepest existing ancestor when the path does not exist."""
        node: yaml.Node = self.root
        key_node: yaml.Node | None = None
        for part in path:
            nxt = None
            if isinstance(node, yaml.MappingNode):
                for k, v in node.value:
                    if _key_of(k) == str(part):
                        nxt = (k, v)  # PyYAML keeps the last of duplicates; so do we
            elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
                if 0 <= part < len(node.value):
                    nxt = (None, node.value[part])
            if nxt is None:
                break
            key_node, node = nxt
        mark = (key_node if key and key_node is not None else node).start_mark
        return mark.line + 1, mark.column + 1

    def problem(self, path: Path_, message: str, *, key: bool = False) -> Problem:
        line, col = self.locate(path, key=key)
        return Problem(self.filename, line, col, message)


def _structure_problems(doc: _Doc) -> tuple[list[Problem], bool]:
    """Duplicate keys, alias cycles and non-scalar keys, each node visited once; the flag says
    whether the tree cannot be constructed (a cycle or a non-scalar key)."""
    problems: list[Problem] = []
    fatal = False
    done: set[int] = set()
    on_path: set[int] = set()

    def at(node: yaml.Node, msg: str, is_fatal: bool = False) -> None:
        nonlocal fatal
        fatal = fatal or is_fatal
        m = node.start_mark
        problems.append(Problem(doc.filename, m.line + 1, m.column + 1, msg))

    def walk(node: yaml.Node, path: Path_) -> None:
        if id(node) in on_path:
            at(node, f"{_label(path)} refers to itself through an alias; allowed: "
                     "aliases of values that do not contain themselves", True)
            return
        if id(node) in done or isinstance(node, yaml.ScalarNode):
            return
        on_path.add(id(node))
        if isinstance(node, yaml.MappingNode):
            seen: dict[str, yaml.Node] = {}
            for k, v in node.value:
                name = _key_of(k)
                if name is None:
                    at(k, f"a key in {_label(path)} is a {k.id}; allowed: plain names as keys",
                       True)
                    walk(v, path)
                    continue
                if name in seen and name != "<<":
                    first = seen[name].start_mark.line + 1
                    at(k, f"duplicate key '{name}' in {_label(path)} (first on line {first}); "
                          "allowed: each key once")
                seen.setdefault(name, k)
                walk(v, (*path, name))
        else:
            for i, child in enumerate(node.value):
                walk(child, (*path, i))
        on_path.discard(id(node))
        done.add(id(node))

    walk(doc.root, ())
    return problems, fatal


def _yaml_problem(filename: str, exc: yaml.MarkedYAMLError) -> Problem:
    mark = exc.problem_mark or exc.context_mark
    line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
    what = exc.problem or "malformed YAML"
    if "'\\t'" in what or "\t" in what:
        allowed = "indent with spaces, never tabs"
    elif isinstance(exc, yaml.constructor.ConstructorError):
        allowed = "plain YAML values (no tags such as !!python/...)"
    elif isinstance(exc, yaml.composer.ComposerError):
        allowed = "one YAML document per file, aliases defined before use"
    else:
        allowed = "well-formed YAML (mind indentation, colons, quotes and brackets)"
    context = f" ({exc.context})" if exc.context else ""
    return Problem(filename, line, col, f"YAML syntax: {what}{context}; allowed: {allowed}")


def _reader_problem(filename: str, text: str, exc: yaml.reader.ReaderError) -> Problem:
    """A character YAML does not allow (control characters, ...), at its position."""
    pos = min(max(exc.position, 0), len(text))
    line = text.count("\n", 0, pos) + 1
    col = pos - (text.rfind("\n", 0, pos) + 1) + 1
    return Problem(filename, line, col, f"the character {exc.character!r} is not allowed in "
                   "YAML; allowed: printable text (tabs only inside quoted values)")


def _normalise(x: Any, path: Path_, doc: _Doc, problems: list[Problem],
               memo: dict[int, Any] | None = None) -> Any:
    """YAML data -> JSON-like data: keys become strings, tuples lists (sets and dates stay,
    so the schema reports their type). Shared (aliased) values are converted once, so an
    alias bomb costs its size on disk, not its expanded size."""
    memo = {} if memo is None else memo
    if isinstance(x, dict | list | tuple) and id(x) in memo:
        return memo[id(x)]
    if isinstance(x, dict):
        out: dict[str, Any] = {}
        memo[id(x)] = out
        for k, v in x.items():
            name = str(k)
            if name in out:
                problems.append(doc.problem((*path, name), f"key '{name}' in {_label(path)} is "
                                            "written twice in different forms; allowed: each "
                                            "key once", key=True))
            out[name] = _normalise(v, (*path, name), doc, problems, memo)
        return out
    if isinstance(x, list | tuple):
        items: list[Any] = []
        memo[id(x)] = items
        items.extend(_normalise(v, (*path, i), doc, problems, memo) for i, v in enumerate(x))
        return items
    return x


# --------------------------------------------------------------------------------------------
# Schema errors -> problems
# --------------------------------------------------------------------------------------------

_TYPE_WORDS = {"number": "a number", "integer": "a whole number", "string": "text",
               "array": "a list", "object": "a mapping", "null": "empty", "boolean": "true/false"}


def _allowed_range(schema: dict[str, Any]) -> str:
    lo = schema.get("minimum")
    xlo = schema.get("exclusiveMinimum")
    hi = schema.get("maximum")
    if lo is not None and hi is not None:
        return f"{lo} to {hi}"
    if xlo is not None:
        return f"more than {xlo}" + (f", at most {hi}" if hi is not None else "")
    if lo is not None:
        return f"at least {lo}"
    if hi is not None:
        return f"at most {hi}"
    return "a number"


def _schema_problems(doc: _Doc, data: Any) -> list[Problem]:
    problems: list[Problem] = []
    for err in _VALIDATOR.iter_errors(data):
        problems.extend(_explain(doc, err))
    return problems


def _explain(doc: _Doc, err: ValidationError) -> Iterator[Problem]:
    path: Path_ = tuple(err.absolute_path)
    where = _label(path)
    kw, inst, sch = err.validator, err.instance, err.schema
    if "propertyNames" in err.relative_schema_path:  # inst is the offending key
        yield doc.problem((*path, inst), f"key '{inst}' in {where} is not allowed; allowed: "
                          f"names matching {err.validator_value}", key=True)
        return
    if kw == "additionalProperties":
        allowed = ", ".join(sch.get("properties", {}))
        known = list(sch.get("properties", {}))
        for extra in sorted(set(inst) - set(known)):
            close = difflib.get_close_matches(extra, known, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            yield doc.problem((*path, extra), f"unknown key '{extra}' in {where}{hint}; "
                              f"allowed: {allowed}", key=True)
        return
    if kw == "required":
        for missing in err.validator_value:
            if missing not in inst:
                yield doc.problem(path, f"{where} lacks the key '{missing}'; required: "
                                  f"{', '.join(err.validator_value)}")
        return
    if kw == "type":
        types = err.validator_value if isinstance(err.validator_value, list) else [
            err.validator_value]
        bad = _show(inst)
        if isinstance(inst, float) and not math.isfinite(inst):
            bad = f"not a finite number ({inst})"
        want = " or ".join(_TYPE_WORDS.get(t, t) for t in types)
        if "integer" in types and isinstance(inst, int | float) and not isinstance(inst, bool):
            want += " in " + _allowed_range(sch)
        yield doc.problem(path, f"{where} is {bad}; allowed: {want}")
        return
    if kw in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
        yield doc.problem(path, f"{where} is {inst}, out of range; allowed: "
                          f"{_allowed_range(sch)}")
        return
    if kw in ("enum", "const"):
        options = err.validator_value if kw == "enum" else [err.validator_value]
        yield doc.problem(path, f"{where} is {_show(inst)}; allowed: "
                          f"{', '.join(str(o) for o in options)}")
        return
    if kw == "pattern":
        yield doc.problem(path, f"{where} is {_show(inst)}; allowed: text matching "
                          f"{err.validator_value}")
        return
    if kw in ("minItems", "minProperties", "minLength"):
        yield doc.problem(path, f"{where} is empty or too short; allowed: at least "
                          f"{err.validator_value} item(s)")
        return
    if kw == "maxItems":
        n = err.validator_value
        allowed = f"exactly {n}" if sch.get("minItems") == n else f"at most {n}"
        yield doc.problem(path, f"{where} has {len(inst)} items; allowed: {allowed}")
        return
    yield doc.problem(path, f"{where}: {err.message}; allowed: see `handshake schema`")


# --------------------------------------------------------------------------------------------
# Semantic checks (run on whatever parts are well typed; the schema reports the rest)
# --------------------------------------------------------------------------------------------


def _num(d: Any, key: str, default: Any = None) -> Any:
    """``d[key]`` if it is a finite number, ``default`` if absent, None if mistyped."""
    if not isinstance(d, dict):
        return default
    if key not in d:
        return default
    v = d[key]
    return v if _is_number(None, v) else None


def _sub(d: Any, key: str) -> dict[str, Any]:
    v = d.get(key) if isinstance(d, dict) else None
    return v if isinstance(v, dict) else {}


def _cubic_of(v: Any) -> OriginCubic | None:
    if isinstance(v, list) and len(v) == 3 and all(_is_number(None, c) for c in v):
        return OriginCubic(*(float(c) for c in v))
    return None


def _semantic_problems(doc: _Doc, data: Any) -> list[Problem]:
    if not isinstance(data, dict):
        return []
    out: list[Problem] = []
    add = out.append
    safety = _sub(data, "safety")
    q_max = _num(safety, "q_max", Q_CEILING)
    if not isinstance(q_max, int | float) or not 0 <= q_max <= Q_CEILING:
        q_max = Q_CEILING  # reported by the schema; keep checking against the device ceiling
    f_max = _num(safety, "f_max_n", DEFAULTS["safety"]["f_max_n"])
    f_trip = _num(safety, "f_h_trip_n", DEFAULTS["safety"]["f_h_trip_n"])
    f_max = f_max if f_max is not None and f_max > 0 else None  # else the schema reports it
    f_trip = f_trip if f_trip is not None and f_trip > 0 else None

    # calibration curves must be increasing where they are used
    cal = _sub(data, "calibration")
    fmap_path: Path_ = ("calibration", "force_map")
    fmap = _cubic_of(cal.get("force_map", DEFAULTS["calibration"]["force_map"]))
    if fmap is not None and isinstance(f_max, int | float) and f_max > 0:
        if not fmap.is_increasing_on(0.0, float(f_max)):
            add(doc.problem(fmap_path, f"calibration.force_map is not increasing on 0..{f_max} N "
                            "(safety.f_max_n); allowed: a3, a2, a1 with a positive slope on that "
                            "range (thesis: 0.02, -2.86, 157.2)"))
    cubic_path: Path_ = ("calibration", "fsr", "cubic")
    cubic = _cubic_of(_sub(cal, "fsr").get("cubic", DEFAULTS["fsr"]["cubic"]))
    if cubic is not None and isinstance(f_trip, int | float):
        turn = _first_turn(cubic)
        if cubic.a1 <= 0 or (turn is not None and cubic(turn) < f_trip):
            reach = f" (it turns at F_h = {cubic(turn):.3g} N)" if turn and cubic.a1 > 0 else ""
            add(doc.problem(cubic_path, f"calibration.fsr.cubic is not increasing up to "
                            f"safety.f_h_trip_n = {f_trip} N{reach}; allowed: a3, a2, a1 with "
                            "a1 > 0, increasing up to the trip force (thesis: 2.86e-9, "
                            "-1.85e-5, 0.049)"))
    q0s = cal.get("q0_by_hand_size")
    if isinstance(q0s, dict):
        for size, q0 in q0s.items():
            if _is_integer(None, q0) and 0 <= q0 <= Q_CEILING and q0 > q_max:
                add(doc.problem(("calibration", "q0_by_hand_size", size),
                                f"q0 {q0} for hand size {size} is above safety.q_max; allowed: "
                                f"0 to {q_max}"))

    # controllers
    ctrl = data.get("controllers") if "controllers" in data else DEFAULTS["controllers"]
    defined = set(ctrl) if isinstance(ctrl, dict) else set()
    for name, c in (ctrl.items() if isinstance(ctrl, dict) else ()):
        if isinstance(c, dict):
            out.extend(_controller_problems(doc, name, c, f_max))

    # phases
    phases = data.get("phases")
    if not isinstance(phases, list):
        return out
    names: dict[str, int] = {}
    for i, ph in enumerate(phases):
        if not isinstance(ph, dict) or ph.get("kind") not in PHASE_KINDS:
            continue
        p: Path_ = ("phases", i)
        name = ph.get("name", ph["kind"])
        if isinstance(name, str):
            if name in names:
                add(doc.problem((*p, "name") if "name" in ph else (*p, "kind"), key=True,
                                message=f"phases[{i}] is named '{name}' like "
                                f"phases[{names[name]}]; allowed: unique phase names (add name: "
                                "to one of them)"))
            names.setdefault(name, i)
        out.extend(_phase_problems(doc, p, ph, q_max, defined, data))
    return out


def _first_turn(c: OriginCubic) -> float | None:
    """The smallest x > 0 where the cubic's slope is zero, if any."""
    roots = np.roots([3.0 * c.a3, 2.0 * c.a2, c.a1]) if (c.a3 or c.a2) else np.array([])
    xs = [float(r.real) for r in roots if abs(r.imag) < 1e-12 and r.real > 0]
    return min(xs) if xs else None


def _controller_problems(doc: _Doc, name: str, c: dict, f_max: Any) -> list[Problem]:
    p: Path_ = ("controllers", name)
    keys = {k for k in ("preset", "w", "F_int", "k") if k in c}
    if keys not in ({"preset"}, {"w", "F_int"}, {"k"}):
        return [doc.problem(p, f"controller {name} has {', '.join(sorted(keys)) or 'nothing'}; "
                            "allowed: {preset: P|C1..C5}, {w, F_int} or {k}")]
    f_int = _num(c, "F_int")
    if isinstance(c.get("preset"), str) and PRESETS.get(c["preset"]):
        f_int = PRESETS[c["preset"]][1]  # type: ignore[index]
    if isinstance(f_int, int | float) and isinstance(f_max, int | float) and f_int > f_max:
        where = (*p, "F_int") if "F_int" in c else (*p, "preset")
        return [doc.problem(where, f"controller {name}'s F_int {f_int} N is above "
                            f"safety.f_max_n {f_max} N; allowed: 0 to {f_max}")]
    return []


def _phase_problems(doc: _Doc, p: Path_, ph: dict, q_max: float, defined: set[str],
                    data: dict) -> list[Problem]:
    out: list[Problem] = []
    add = out.append
    kind = ph["kind"]
    dflt = DEFAULTS[kind]

    def tick(key: str, value: Any, path: Path_) -> None:
        if _is_integer(None, value) and 0 <= value <= Q_CEILING and value > q_max:
            add(doc.problem(path, f"{_label(path)} is {value}, above safety.q_max; allowed: 0 to "
                            f"{int(q_max)}"))

    def controller(ref: Any, path: Path_) -> None:
        if isinstance(ref, str) and ref not in defined:
            add(doc.problem(path, f"{_label(path)} names the controller '{ref}', which is not "
                            f"defined; allowed: {', '.join(sorted(defined)) or 'none defined'}"))

    if kind == "calibrate_q0":
        for key in ("start_q", "q_limit"):
            tick(key, ph.get(key), (*p, key))
        lo, hi = _num(ph, "start_q", dflt["start_q"]), _num(ph, "q_limit", dflt["q_limit"])
        if isinstance(lo, int) and isinstance(hi, int) and lo >= hi:
            add(doc.problem((*p, "q_limit"), f"{_label((*p, 'q_limit'))} {hi} is not above "
                            f"start_q {lo}; allowed: start_q < q_limit"))
        size = ph.get("hand_size")
        sizes = _sub(data, "calibration").get("q0_by_hand_size",
                                              DEFAULTS["calibration"]["q0_by_hand_size"])
        if _is_integer(None, size) and isinstance(sizes, dict) and str(size) not in {
                str(k) for k in sizes}:
            add(doc.problem((*p, "hand_size"), f"hand size {size} is not in "
                            "calibration.q0_by_hand_size; allowed: "
                            f"{', '.join(str(k) for k in sizes)}"))
        if "hand_size" in ph and ph.get("mode", dflt["mode"]) != "hand_size":
            add(doc.problem((*p, "hand_size"), "hand_size is only used with mode: hand_size; "
                            "allowed: remove it, or set mode: hand_size"))
    elif kind == "step":
        levels = ph.get("levels")
        if isinstance(levels, list):
            for j, lv in enumerate(levels):
                tick("levels", lv, (*p, "levels", j))
    elif kind == "pseudorandom":
        if "seed" not in ph:
            add(doc.problem(p, f"{_label(p)} (pseudorandom) has no seed; allowed: seed: <integer "
                            ">= 0> so every participant gets the same order (thesis: 44)"))
        for key in ("q_min", "q_max"):
            tick(key, ph.get(key), (*p, key))
        lo, hi = _num(ph, "q_min", dflt["q_min"]), _num(ph, "q_max", dflt["q_max"])
        count = _num(ph, "count", dflt["count"])
        if isinstance(lo, int) and isinstance(hi, int):
            if lo >= hi:
                add(doc.problem((*p, "q_max") if "q_max" in ph else p,
                                f"{_label(p)}: q_min {lo} is not below q_max {hi}; allowed: "
                                "q_min < q_max"))
            elif isinstance(count, int) and count > hi - lo + 1:
                add(doc.problem((*p, "count") if "count" in ph else p,
                                f"{_label(p)}: count {count} exceeds the {hi - lo + 1} distinct "
                                f"levels in {lo}..{hi}; allowed: at most {hi - lo + 1}"))
    elif kind == "delay_preference":
        controller(ph.get("controller", dflt["controller"]),
                   (*p, "controller") if "controller" in ph else (*p, "kind"))
        lo, hi = _num(ph, "min_s", dflt["min_s"]), _num(ph, "max_s", dflt["max_s"])
        start, step = _num(ph, "start_s", dflt["start_s"]), _num(ph, "step_s", dflt["step_s"])
        if None not in (lo, hi) and lo >= hi:
            add(doc.problem((*p, "max_s") if "max_s" in ph else p,
                            f"{_label(p)}: max_s {hi} is not above min_s {lo}; allowed: "
                            "min_s < max_s"))
        elif None not in (lo, hi, start) and not lo <= start <= hi:
            add(doc.problem((*p, "start_s") if "start_s" in ph else p,
                            f"{_label(p)}: start_s {start} is outside min_s..max_s; allowed: "
                            f"{lo} to {hi}"))
        elif None not in (lo, hi, step) and step > 0 and step > hi - lo:
            add(doc.problem((*p, "step_s") if "step_s" in ph else p,
                            f"{_label(p)}: step_s {step} is wider than min_s..max_s; allowed: "
                            f"more than 0, at most {hi - lo:g}"))
    elif kind == "fsr_calibration":
        lc = ph.get("load_cell")
        lc = lc if isinstance(lc, dict) else {}
        lcp: Path_ = (*p, "load_cell") if "load_cell" in ph else p
        has_file = lc.get("file") is not None
        channel = lc.get("channel", None if has_file else DEFAULTS["load_cell"]["channel"])
        if has_file == (channel is not None):
            add(doc.problem(lcp, f"{_label(lcp)} needs exactly one source; allowed: channel: "
                            "<board channel> or file: <CSV path> (with column:)"))
        elif _is_integer(None, channel):
            channels = _num(_sub(_sub(data, "hardware"), "sensors"), "channels",
                            DEFAULTS["sensors"]["channels"])
            if channel < 3:
                add(doc.problem((*lcp, "channel"), f"load cell channel {channel} is an FSR "
                                "(channels 0..2); allowed: 3 or above"))
            elif _is_integer(None, channels) and channel >= channels:
                add(doc.problem((*lcp, "channel"), f"load cell channel {channel} is not "
                                f"streamed: hardware.sensors.channels is {channels}; allowed: "
                                f"channels: {channel + 1} or more, or channel below {channels}"))
    elif kind == "user_study":
        ctrls = ph.get("controllers", dflt["controllers"])
        cp: Path_ = (*p, "controllers")
        if isinstance(ctrls, list):
            seen: set[str] = set()
            for j, ref in enumerate(ctrls):
                where = (*cp, j) if "controllers" in ph else (*p, "kind")
                controller(ref, where)
                if isinstance(ref, str) and ref in seen:
                    add(doc.problem(where, f"controller '{ref}' is listed twice in "
                                    f"{_label(cp)}; allowed: each once (use repetitions)"))
                if isinstance(ref, str):
                    seen.add(ref)
        if ph.get("order", dflt["order"]) == "shuffled" and ph.get("seed") is None:
            add(doc.problem((*p, "order"), f"{_label(p)} has order: shuffled but no seed; "
                            "allowed: seed: <integer >= 0> (the per-participant order is "
                            "derived from it), or order: blocks"))
        qs = ph.get("questions")
        if isinstance(qs, list):
            ids: set[str] = set()
            for j, q in enumerate(qs):
                qid = q.get("id") if isinstance(q, dict) else None
                if isinstance(qid, str) and qid in ids:
                    add(doc.problem((*p, "questions", j, "id"), f"question id '{qid}' is used "
                                    "twice; allowed: unique ids (Q1..Q5)"))
                if isinstance(qid, str):
                    ids.add(qid)
    return out


# --------------------------------------------------------------------------------------------
# Building the typed Protocol
# --------------------------------------------------------------------------------------------


def _merged(defaults: dict[str, Any], given: dict[str, Any] | None) -> dict[str, Any]:
    out = copy.deepcopy(defaults)
    out.update(given or {})
    return out


def _build_controller(name: str, c: dict[str, Any]) -> ControllerSpec:
    def num(key: str) -> float | None:
        return None if c.get(key) is None else float(c[key])

    return ControllerSpec(name=name, preset=c.get("preset"), w=num("w"), F_int=num("F_int"),
                          k=num("k"))


def _build_phase(ph: dict[str, Any]) -> PhaseSpec:
    kind = ph["kind"]
    v = _merged(DEFAULTS[kind], ph)
    v.setdefault("name", kind)
    v.pop("kind")
    if kind == "calibrate_q0":
        return CalibrateQ0Spec(
            name=v["name"], mode=v["mode"], coarse_step=v["coarse_step"],
            fine_step=v["fine_step"], auto_speed_ticks_per_s=float(v["auto_speed_ticks_per_s"]),
            start_q=v["start_q"], q_limit=v["q_limit"], hand_size=v["hand_size"],
        )
    if kind == "step":
        return StepSpec(name=v["name"], levels=tuple(v["levels"]), hold_s=float(v["hold_s"]),
                        repeats=v["repeats"], rest_s=float(v["rest_s"]))
    if kind == "pseudorandom":
        return PseudorandomSpec(
            name=v["name"], count=v["count"], q_min=v["q_min"], q_max=v["q_max"],
            hold_s=float(v["hold_s"]), repeats=v["repeats"], seed=v["seed"],
            rest_s=float(v["rest_s"]),
        )
    if kind == "delay_preference":
        return DelayPreferenceSpec(
            name=v["name"], controller=v["controller"], min_s=float(v["min_s"]),
            max_s=float(v["max_s"]), step_s=float(v["step_s"]), start_s=float(v["start_s"]),
            max_duration_s=float(v["max_duration_s"]),
        )
    if kind == "fsr_calibration":
        lc = dict(v.get("load_cell") or {})
        if lc.get("file") is not None:
            lc.setdefault("channel", None)
        lc = _merged(DEFAULTS["load_cell"], lc)
        npc = lc["newton_per_count"]
        if npc is None:
            npc = 0.1 if lc["channel"] is not None else 1.0
        return FsrCalibrationSpec(
            name=v["name"], runs=v["runs"], duration_s=float(v["duration_s"]),
            load_cell=LoadCellSpec(channel=lc["channel"], file=lc["file"],
                                   newton_per_count=float(npc), column=lc["column"]),
        )
    return UserStudySpec(
        name=v["name"], controllers=tuple(v["controllers"]), repetitions=v["repetitions"],
        order=v["order"], seed=v["seed"], max_trial_s=float(v["max_trial_s"]),
        max_handshakes=v["max_handshakes"],
        questions=tuple(Question(**q) for q in v["questions"]), scale=v["scale"],
    )


def _build(data: dict[str, Any], path: Path, text: str, sha256: str) -> Protocol:
    hw = data.get("hardware") or {}
    cal = data.get("calibration") or {}
    hand = _merged(DEFAULTS["hand"], hw.get("hand"))
    sens = _merged(DEFAULTS["sensors"], hw.get("sensors"))
    fsr = _merged(DEFAULTS["fsr"], cal.get("fsr"))
    calib = _merged(DEFAULTS["calibration"], cal)
    safety = _merged(DEFAULTS["safety"], data.get("safety"))
    ctrls = data.get("controllers", DEFAULTS["controllers"])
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
        rate_hz=float(data.get("rate_hz", DEFAULTS["rate_hz"])),
        delay_s=float(data.get("delay_s", DEFAULTS["delay_s"])),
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
        ),
        controllers={n: _build_controller(n, c) for n, c in ctrls.items()},
        phases=tuple(_build_phase(ph) for ph in data["phases"]),
    )


# --------------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------------


def _analyse(text: str, filename: str) -> tuple[list[Problem], dict[str, Any] | None]:
    """Every problem in ``text``, and the normalised data when there are none."""
    try:
        loader = yaml.SafeLoader(text)
    except yaml.reader.ReaderError as exc:
        return [_reader_problem(filename, text, exc)], None
    try:
        try:
            root = loader.get_single_node()
        except yaml.MarkedYAMLError as exc:
            return [_yaml_problem(filename, exc)], None
        except yaml.reader.ReaderError as exc:
            return [_reader_problem(filename, text, exc)], None
        except RecursionError:
            return [Problem(filename, 1, 1, "YAML nested too deeply; allowed: the shallow "
                            "structure of `handshake schema`")], None
        if root is None:
            return [Problem(filename, 1, 1, "the file is empty; allowed: a mapping with at "
                            "least name: and phases:")], None
        doc = _Doc(filename, root)
        problems, fatal = _structure_problems(doc)
        if fatal:
            return problems, None  # construction would recurse forever or fail on the keys
        try:
            raw = loader.construct_document(root)
        except yaml.MarkedYAMLError as exc:
            return [*problems, _yaml_problem(filename, exc)], None
        except (ValueError, TypeError, RecursionError, OverflowError) as exc:
            m = root.start_mark
            return [*problems, Problem(filename, m.line + 1, m.column + 1,
                                       f"cannot read a value: {str(exc)[:120]}; allowed: plain "
                                       "numbers, text, lists and mappings")], None
    finally:
        loader.dispose()
    data = _normalise(raw, (), doc, problems)
    problems.extend(_schema_problems(doc, data))
    problems.extend(_semantic_problems(doc, data))
    problems = sorted(set(problems), key=lambda p: (p.line, p.col, p.message))
    return problems, (data if not problems else None)


def validate_text(text: str, filename: str) -> list[Problem]:
    """Every problem in a protocol's text (empty when it is valid). Never raises for bad text."""
    return _analyse(text, filename)[0]


def parse_text(text: str, filename: str = "<protocol>", path: Path | None = None) -> Protocol:
    """A Protocol from text (raises ProtocolError); ``path`` defaults to ``filename``."""
    problems, data = _analyse(text, filename)
    if problems or data is None:
        raise ProtocolError(problems)
    sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
    return _build(data, Path(path if path is not None else filename), text, sha)


def load_protocol(path: str | Path) -> Protocol:
    """Read, validate and type a protocol file; raises ProtocolError. Never opens a port."""
    p = Path(path)
    name = str(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ProtocolError([Problem(name, 1, 1, f"cannot read the file ({exc.strerror}); "
                                     "allowed: a readable YAML file")]) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        col = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise ProtocolError([Problem(name, line, col, "the file is not UTF-8 text; allowed: "
                                     "UTF-8")]) from None
    problems, data = _analyse(text, name)
    if problems or data is None:
        raise ProtocolError(problems)
    return _build(data, p, text, hashlib.sha256(raw).hexdigest())
