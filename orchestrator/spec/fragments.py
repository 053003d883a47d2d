"""Small JSON Schema builders shared by the core schema and every phase kind's fragment, and the
type checks the validator uses (a number is finite and never a boolean)."""

from __future__ import annotations

import math
from typing import Any

from jsonschema import Draft202012Validator, validators

from hardware.base import DEVICE_Q_MAX


def number(desc: str, default: Any = None, **limits: float) -> dict[str, Any]:
    s: dict[str, Any] = {"type": "number", "description": desc, **limits}
    if default is not None:
        s["default"] = default
    return s


def integer(desc: str, default: Any = None, **limits: int) -> dict[str, Any]:
    s: dict[str, Any] = {"type": "integer", "description": desc, **limits}
    if default is not None:
        s["default"] = default
    return s


def obj(props: dict[str, Any], desc: str, required: tuple[str, ...] = ()) -> dict[str, Any]:
    s: dict[str, Any] = {
        "type": "object",
        "description": desc,
        "properties": props,
        "additionalProperties": False,
    }
    if required:
        s["required"] = list(required)
    return s


def tick(desc: str, default: int | None = None) -> dict[str, Any]:
    return integer(desc, default, minimum=0, maximum=DEVICE_Q_MAX)


def positive(desc: str, default: Any = None) -> dict[str, Any]:
    return number(desc, default, exclusiveMinimum=0)


def cubic(desc: str, default: list[float]) -> dict[str, Any]:
    return {
        "type": "array",
        "description": desc,
        "items": {"type": "number"},
        "minItems": 3,
        "maxItems": 3,
        "default": default,
    }


NAME = {"type": "string", "pattern": "^[a-z0-9_-]{1,64}$"}
CONTROLLER_NAME = {"type": "string", "pattern": "^[A-Za-z][A-Za-z0-9_]{0,31}$"}


def is_number(_checker: Any, x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def is_integer(_checker: Any, x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


# Draft 2020-12 with YAML's numbers: a bool is neither a number nor an integer, and a number is
# finite (protocols and rig profiles are checked by it alike)
YamlValidator = validators.extend(
    Draft202012Validator,
    type_checker=Draft202012Validator.TYPE_CHECKER.redefine_many(
        {"number": is_number, "integer": is_integer}),
)
