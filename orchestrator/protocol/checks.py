"""Semantic checks a schema cannot express: curves that must increase, closures above
``safety.q_max``, controllers that are not defined, unique phase names. Each phase kind checks
its own keys (``PhaseKind.check``); this module checks the rest and calls them."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from jsonschema import Draft202012Validator, validators

from hardware.base import DEVICE_Q_MAX
from hardware.fsr.model import OriginCubic
from orchestrator.control.controllers import PRESETS, shorthand_type
from orchestrator.spec.defaults import CORE_DEFAULTS
from orchestrator.spec.fragments import is_integer, is_number, obj
from orchestrator.spec.participant_info import field_problems
from orchestrator.spec.problems import Problem
from orchestrator.spec.yamldoc import Doc, Path_

if TYPE_CHECKING:
    from orchestrator.protocol.registry import Registry

_Validator = validators.extend(Draft202012Validator,
                               type_checker=Draft202012Validator.TYPE_CHECKER.redefine_many(
                                   {"number": is_number, "integer": is_integer}))


def _num(d: Any, key: str, default: Any = None) -> Any:
    """``d[key]`` if it is a finite number, ``default`` if absent, None if mistyped."""
    if not isinstance(d, dict):
        return default
    if key not in d:
        return default
    v = d[key]
    return v if is_number(None, v) else None


def _sub(d: Any, key: str) -> dict[str, Any]:
    v = d.get(key) if isinstance(d, dict) else None
    return v if isinstance(v, dict) else {}


def _cubic_of(v: Any) -> OriginCubic | None:
    if isinstance(v, list) and len(v) == 3 and all(is_number(None, c) for c in v):
        return OriginCubic(*(float(c) for c in v))
    return None


def semantic_problems(doc: Doc, data: Any, reg: Registry) -> list[Problem]:
    if not isinstance(data, dict):
        return []
    out: list[Problem] = []
    add = out.append
    safety = _sub(data, "safety")
    q_max = _num(safety, "q_max", DEVICE_Q_MAX)
    if not isinstance(q_max, int | float) or not 0 <= q_max <= DEVICE_Q_MAX:
        q_max = DEVICE_Q_MAX  # reported by the schema; keep checking against the device ceiling
    f_max = _num(safety, "f_max_n", CORE_DEFAULTS["safety"]["f_max_n"])
    f_trip = _num(safety, "f_h_trip_n", CORE_DEFAULTS["safety"]["f_h_trip_n"])
    f_max = f_max if f_max is not None and f_max > 0 else None  # else the schema reports it
    f_trip = f_trip if f_trip is not None and f_trip > 0 else None

    if f_max is not None and f_trip is not None and f_max >= f_trip:
        add(doc.problem(("safety", "f_max_n") if "f_max_n" in safety else ("safety",),
                        f"safety.f_max_n {f_max} N is not below safety.f_h_trip_n {f_trip} N; "
                        "allowed: a force ceiling below the trip (the ceiling must act first)"))

    add_all = out.extend
    add_all(_watchdog_problems(doc, data, safety))
    add_all(_guardian_problems(doc, safety))

    for path, message in field_problems(data.get("participant_info")):
        add(doc.problem(path, message))

    # calibration curves must be increasing where they are used
    cal = _sub(data, "calibration")
    fmap_path: Path_ = ("calibration", "force_map")
    fmap = _cubic_of(cal.get("force_map", CORE_DEFAULTS["calibration"]["force_map"]))
    if fmap is not None and isinstance(f_max, int | float) and f_max > 0:
        if not fmap.is_increasing_on(0.0, float(f_max)):
            add(doc.problem(fmap_path, f"calibration.force_map is not increasing on 0..{f_max} N "
                            "(safety.f_max_n); allowed: a3, a2, a1 with a positive slope on that "
                            "range (thesis: 0.02, -2.86, 157.2)"))
    cubic_path: Path_ = ("calibration", "fsr", "cubic")
    cubic = _cubic_of(_sub(cal, "fsr").get("cubic", CORE_DEFAULTS["fsr"]["cubic"]))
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
            if is_integer(None, q0) and 0 <= q0 <= DEVICE_Q_MAX and q0 > q_max:
                add(doc.problem(("calibration", "q0_by_hand_size", size),
                                f"q0 {q0} for hand size {size} is above safety.q_max; allowed: "
                                f"0 to {q_max}"))

    # controllers
    ctrl = data.get("controllers") if "controllers" in data else CORE_DEFAULTS["controllers"]
    defined = set(ctrl) if isinstance(ctrl, dict) else set()
    for name, c in (ctrl.items() if isinstance(ctrl, dict) else ()):
        if isinstance(c, dict):
            found = _controller_problems(doc, name, c, f_max)
            out.extend(found or _controller_builds(doc, name, c, reg))

    # phases: each kind checks its own
    from orchestrator.phases.kind import CheckContext  # lazy: the phases import this package
    from orchestrator.protocol.registry import guarded

    phases = data.get("phases")
    if not isinstance(phases, list):
        return out
    kinds = reg.phases
    ctx = CheckContext(doc, data, q_max, f_max, defined, out, f_h_trip_n=f_trip,
                       rate_limit_ticks_per_s=_num(safety, "rate_limit_ticks_per_s",
                                                   CORE_DEFAULTS["safety"]["rate_limit_ticks_per_s"]),
                       sensor_channels=_channels(data), q0_by_hand_size=_q0_table(cal))
    names: dict[str, int] = {}
    for i, ph in enumerate(phases):
        if not isinstance(ph, dict) or not isinstance(ph.get("kind"), str) or (
                ph["kind"] not in kinds):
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
        kind = kinds[ph["kind"]]
        guarded(kind.package, f"phase kind '{kind.name}': check() of phases[{i}]", kind.check,
                ctx, ph, p)
    return out


def _channels(data: dict) -> int | None:
    """The channels the board streams as the protocol writes them; None when it does not
    (the rig profile's sensor says, checked with the rig: ``rigfile.capability``) or when
    mistyped."""
    n = _num(_sub(_sub(data, "hardware"), "sensors"), "channels")
    return n if is_integer(None, n) else None


def _q0_table(cal: dict[str, Any]) -> dict[int, int]:
    """The hand-size table the run will use (written or default), its well-formed rows."""
    table = cal.get("q0_by_hand_size", CORE_DEFAULTS["calibration"]["q0_by_hand_size"])
    out: dict[int, int] = {}
    for k, v in (table.items() if isinstance(table, dict) else ()):
        if str(k).isdigit() and is_integer(None, v):
            out[int(k)] = v
    return out


def _watchdog_problems(doc: Doc, data: dict, safety: dict[str, Any]) -> list[Problem]:
    """The sensor watchdog must outlast the gap between two frames plus a tick: shorter, and
    every trial suspends on a heartbeat that can never be fresh enough (and never resumes)."""
    hardware = _sub(data, "hardware")
    sensors = _sub(hardware, "sensors")
    watchdog = _num(safety, "sensor_watchdog_s", CORE_DEFAULTS["safety"]["sensor_watchdog_s"])
    frame_hz = _num(sensors, "rate_hz", CORE_DEFAULTS["sensors"]["rate_hz"])
    loop_hz = _num(data, "rate_hz", CORE_DEFAULTS["rate_hz"])
    if not all(isinstance(v, int | float) and v > 0 for v in (watchdog, frame_hz, loop_hz)):
        return []  # the schema reports these
    shortest = 2.0 / frame_hz + 1.0 / loop_hz
    if watchdog >= shortest:
        return []
    where: Path_ = (("safety", "sensor_watchdog_s") if "sensor_watchdog_s" in safety
                    else ("hardware", "sensors", "rate_hz"))
    return [doc.problem(where, f"safety.sensor_watchdog_s {watchdog:g} s is shorter than two "
                        f"sensor frames at hardware.sensors.rate_hz {frame_hz:g} plus one "
                        f"control tick at rate_hz {loop_hz:g} ({shortest:.3g} s): every trial "
                        f"would stop on a stale heartbeat; allowed: at least {shortest:.3g} s, "
                        "or a faster sensor rate")]


def _guardian_problems(doc: Doc, safety: dict[str, Any]) -> list[Problem]:
    """A frozen run must be opened no later than a running one on stale sensors would be
    (left out, the bound is the default or the watchdog, whichever is shorter)."""
    if "guardian_timeout_s" not in safety:
        return []
    bound = safety["guardian_timeout_s"]
    watchdog = _num(safety, "sensor_watchdog_s", CORE_DEFAULTS["safety"]["sensor_watchdog_s"])
    if not all(isinstance(v, int | float) and v > 0 for v in (bound, watchdog)):
        return []  # the schema reports these
    if bound <= watchdog:
        return []
    return [doc.problem(("safety", "guardian_timeout_s"),
                        f"safety.guardian_timeout_s {bound:g} s is longer than "
                        f"safety.sensor_watchdog_s {watchdog:g} s: a frozen run would hold the "
                        "hand closed longer than stale sensor data may; allowed: at most "
                        f"{watchdog:g} s")]


def _controller_builds(doc: Doc, name: str, c: dict, reg: Registry) -> list[Problem]:
    """Build the controller now, so a type's own refusal (or a plug-in's failure) is a
    problem at its YAML entry, never an exception once the hand is on."""
    from orchestrator.control.controllers import controller_from_spec

    types = reg.controllers
    ctype = types.get(c.get("type") or shorthand_type(c) or "")
    if ctype is None or not _Validator(obj({"type": {"const": ctype.name}, **ctype.properties},
                                           ctype.description, ctype.required)).is_valid(
            {"type": ctype.name, **c}):
        return []  # the schema reports what is wrong with the entry: one cause, one error
    try:
        controller_from_spec(name, c, types)
    except Exception as exc:  # a type's build is any package's code
        source = ""
        if c.get("type") in types:
            package = reg.controller_package(c["type"])
            source = f" (type '{c['type']}' from package '{package}')"
        if not isinstance(exc, KeyError | ValueError | TypeError):  # not about the values:
            # the failure itself is the news (a file the type reads is missing, ...)
            return [doc.problem(("controllers", name), f"controller {name}{source} cannot be "
                                f"built: {type(exc).__name__}: {str(exc)[:160]}; allowed: the "
                                "parameters its type accepts (`handshake plugins` lists the "
                                "types)")]
        given = ", ".join(f"{k}: {v!r}" for k, v in c.items() if k != "type") or "none"
        if isinstance(exc, KeyError) and exc.args and isinstance(exc.args[0], str):
            given += f"; it needs '{exc.args[0]}', which is not given"
        accepted = ", ".join(f"{k} ({_words(s)})" for k, s in ctype.properties.items())
        return [doc.problem(("controllers", name), f"controller {name}{source} cannot be built "
                            f"from its parameters ({given}); allowed: the parameters its type "
                            f"accepts: {accepted or 'none'} (`handshake plugins` lists the "
                            "types)")]
    return []


def _words(schema: object) -> str:
    """A parameter's schema in a few words: its type, or its choices."""
    if isinstance(schema, dict) and "enum" in schema:
        return "one of " + ", ".join(map(str, schema["enum"]))
    t = schema.get("type") if isinstance(schema, dict) else None
    return " or ".join(t) if isinstance(t, list) else str(t or "any value")


def _first_turn(c: OriginCubic) -> float | None:
    """The smallest x > 0 where the cubic's slope is zero, if any."""
    roots = np.roots([3.0 * c.a3, 2.0 * c.a2, c.a1]) if (c.a3 or c.a2) else np.array([])
    xs = [float(r.real) for r in roots if abs(r.imag) < 1e-12 and r.real > 0]
    return min(xs) if xs else None


def _controller_problems(doc: Doc, name: str, c: dict, f_max: Any) -> list[Problem]:
    p: Path_ = ("controllers", name)
    keys = {k for k in ("preset", "w", "F_int", "k") if k in c}
    if "type" not in c and keys not in ({"preset"}, {"w", "F_int"}, {"k"}):
        return [doc.problem(p, f"controller {name} has {', '.join(sorted(keys)) or 'nothing'}; "
                            "allowed: {preset: P|C1..C5}, {w, F_int} or {k}")]
    f_int = _num(c, "F_int")
    if isinstance(c.get("preset"), str) and c["preset"] in PRESETS:
        f_int = getattr(PRESETS[c["preset"]], "F_int", None)
    if isinstance(f_int, int | float) and isinstance(f_max, int | float) and f_int > f_max:
        where = (*p, "F_int") if "F_int" in c else (*p, "preset")
        return [doc.problem(where, f"controller {name}'s F_int {f_int} N is above "
                            f"safety.f_max_n {f_max} N; allowed: 0 to {f_max}")]
    return []

