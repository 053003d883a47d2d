"""JSON Schema errors turned into problems an operator can act on: what is wrong, where, and
what is allowed."""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterator
from typing import Any

from jsonschema.exceptions import ValidationError

from orchestrator.spec.problems import Problem
from orchestrator.spec.yamldoc import Doc, Path_, label, show

TYPE_WORDS = {"number": "a number", "integer": "a whole number", "string": "text",
               "array": "a list", "object": "a mapping", "null": "empty", "boolean": "true/false"}


def allowed_range(schema: dict[str, Any]) -> str:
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


def schema_problems(doc: Doc, data: Any, validator: Any) -> list[Problem]:
    """Every schema error in ``data``, explained."""
    problems: list[Problem] = []
    for err in validator.iter_errors(data):
        problems.extend(explain(doc, err))
    return problems


def explain(doc: Doc, err: ValidationError) -> Iterator[Problem]:
    path: Path_ = tuple(err.absolute_path)
    where = label(path)
    # jsonschema types these as "maybe unset"; an error from iter_errors always has them
    kw: Any = err.validator
    inst: Any = err.instance
    sch: Any = err.schema
    value: Any = err.validator_value
    if "propertyNames" in err.relative_schema_path:  # inst is the offending key
        yield doc.problem((*path, inst), f"key '{inst}' in {where} is not allowed; allowed: "
                          f"names matching {value}", key=True)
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
        for missing in value:
            if missing not in inst:
                yield doc.problem(path, f"{where} lacks the key '{missing}'; required: "
                                  f"{', '.join(value)}")
        return
    if kw == "type":
        types = value if isinstance(value, list) else [
            value]
        bad = show(inst)
        if isinstance(inst, float) and not math.isfinite(inst):
            bad = f"not a finite number ({inst})"
        want = " or ".join(TYPE_WORDS.get(str(t), str(t)) for t in types)
        if "integer" in types and isinstance(inst, int | float) and not isinstance(inst, bool):
            want += " in " + allowed_range(sch)
        yield doc.problem(path, f"{where} is {bad}; allowed: {want}")
        return
    if kw in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
        why = f" ({sch['x-why']})" if kw == "maximum" and "x-why" in sch else ""
        yield doc.problem(path, f"{where} is {inst}, out of range; allowed: "
                          f"{allowed_range(sch)}{why}")
        return
    if kw in ("enum", "const"):
        options = value if kw == "enum" else [value]
        close = difflib.get_close_matches(inst, [str(o) for o in options], n=1) if isinstance(
            inst, str) else []
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        if kw == "enum" and "x-unknown" in sch and isinstance(inst, str):  # a name to install
            yield doc.problem(path, f"{where}: unknown {sch['x-unknown']} '{inst}'{hint}; "
                              f"installed: {', '.join(str(o) for o in options)}"
                              f"{sch.get('x-hint', '')}")
            return
        yield doc.problem(path, f"{where} is {show(inst)}{hint}; allowed: "
                          f"{', '.join(str(o) for o in options)}")
        return
    if kw == "pattern":
        yield doc.problem(path, f"{where} is {show(inst)}; allowed: text matching "
                          f"{value}")
        return
    if kw in ("minItems", "minProperties", "minLength"):
        yield doc.problem(path, f"{where} is empty or too short; allowed: at least "
                          f"{value} item(s)")
        return
    if kw == "maxItems":
        n = value
        allowed = f"exactly {n}" if sch.get("minItems") == n else f"at most {n}"
        yield doc.problem(path, f"{where} has {len(inst)} items; allowed: {allowed}")
        return
    yield doc.problem(path, f"{where}: {err.message}; allowed: see `handshake schema`")

