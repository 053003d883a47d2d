"""A device's driver settings, declared once as :class:`Param` (``HandKind.settings``,
``SensorKind.settings`` and ``SensorKind.model_params``): the defaults filled in, unknown keys
and values out of range refused with a message that says what is allowed, and the same
declaration as a JSON Schema fragment for the files that give the settings."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from orchestrator.api import JSON, Param, Schema

_JSON_TYPE = {bool: "boolean", int: "integer", float: "number", str: "string",
              list: "array", tuple: "array", dict: "object"}


class SettingsError(ValueError):
    """A device setting the kind does not declare, or a value it does not allow."""


def settings_for(params: Sequence[Param], given: Mapping[str, object] | None,
                 what: str) -> dict[str, JSON]:
    """``given`` completed with each declared default and checked against its Param."""
    given = dict(given or {})
    known = {p.name: p for p in params}
    for key in given:
        if key not in known:
            allowed = ", ".join(known) or "none"
            raise SettingsError(f"{what}: unknown setting {key!r}; allowed: {allowed}")
    out: dict[str, JSON] = {}
    for p in params:
        if p.name not in given and p.required:
            raise SettingsError(f"{what}: setting {p.name!r} is required ({p.help})")
        out[p.name] = _checked(p, given.get(p.name, p.default), what)
    return out


def whole(settings: Mapping[str, JSON], name: str) -> int:
    """The whole-number setting ``name`` (after :func:`settings_for`)."""
    value = settings[name]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SettingsError(f"setting {name}={value!r} is not a whole number")
    return int(value)


def number(settings: Mapping[str, JSON], name: str) -> float:
    """The number setting ``name`` (after :func:`settings_for`)."""
    value = settings[name]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SettingsError(f"setting {name}={value!r} is not a number")
    return float(value)


def numbers(settings: Mapping[str, JSON], name: str) -> tuple[float, ...]:
    """The list-of-numbers setting ``name`` (after :func:`settings_for`)."""
    value = settings[name]
    if not isinstance(value, list | tuple) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value):
        raise SettingsError(f"setting {name}={value!r} is not a list of numbers")
    return tuple(float(v) for v in value)  # type: ignore[arg-type]


def _checked(p: Param, value: object, what: str) -> JSON:
    where = f"{what}: setting {p.name}={value!r}"
    default = p.default
    if isinstance(default, bool) or isinstance(value, bool):
        if not isinstance(value, bool) and default is not None:
            raise SettingsError(f"{where} is not true/false")
        return value  # type: ignore[return-value]
    if isinstance(default, int | float) and not isinstance(value, int | float):
        raise SettingsError(f"{where} is not a number")
    if isinstance(default, int) and isinstance(value, float):
        if not value.is_integer():
            raise SettingsError(f"{where} is not a whole number")
        value = int(value)
    if isinstance(default, float) and isinstance(value, int):
        value = float(value)
    if isinstance(value, int | float):
        for bound, ok, word in ((p.minimum, lambda b: value >= b, "at least"),
                                (p.maximum, lambda b: value <= b, "at most"),
                                (p.above, lambda b: value > b, "above")):
            if bound is not None and not ok(bound):
                unit = f" {p.unit}" if p.unit else ""
                raise SettingsError(f"{where}: allowed: {word} {bound:g}{unit}")
    if isinstance(value, tuple):
        value = list(value)
    return value  # type: ignore[return-value]


def settings_schema(params: Sequence[Param], help: str = "") -> Schema:
    """The declared settings as one JSON Schema object (no other keys allowed)."""
    props: dict[str, JSON] = {}
    for p in params:
        s: dict[str, JSON] = {}
        kind = _JSON_TYPE.get(type(p.default))
        if kind == "number":
            s["type"] = "number"
        elif kind is not None:
            s["type"] = kind
        if p.help:
            s["description"] = f"{p.help} ({p.unit})" if p.unit else p.help
        for key, v in (("minimum", p.minimum), ("maximum", p.maximum),
                       ("exclusiveMinimum", p.above)):
            if v is not None:
                s[key] = v
        if p.default is not None:
            s["default"] = list(p.default) if isinstance(p.default, tuple) else p.default
        props[p.name] = s
    return {"type": "object", "description": help, "properties": props,
            "additionalProperties": False}
