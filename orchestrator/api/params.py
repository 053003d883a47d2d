"""Phase parameters declared once: each field of a kind's spec dataclass carries its
:class:`Param` (help, unit, range) in ``Annotated``, and its default is the field's default.

From that one declaration come the kind's defaults, its JSON Schema fragment (so the range
checks report ``file:line:col`` like every schema problem), the checks every closure and every
controller name gets (``safety.q_max``, ``controllers:``), and the build of the typed spec::

    @dataclass(frozen=True, slots=True, kw_only=True)
    class GripSpec(PhaseSpec):
        hold_s: Annotated[float, Param("seconds to hold", unit="s", above=0)] = 2.0
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Annotated, Literal, TypeAlias, Union, get_args, get_origin

from hardware.base import DEVICE_Q_MAX
from orchestrator.control.jsonvalue import JSON as JSON  # re-exported: the API's name for it
from orchestrator.spec.fragments import CONTROLLER_NAME

Schema: TypeAlias = dict[str, JSON]  # a JSON Schema fragment


@dataclass(frozen=True, slots=True)
class Param:
    """One phase parameter: what it means, in what unit, and which values are allowed. For a
    tuple field the help and range describe each item; ``min_items``/``max_items`` the list."""

    help: str = ""
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    above: float | None = None  # exclusive minimum
    min_items: int | None = None
    max_items: int | None = None
    min_length: int | None = None
    closure: bool = False  # ticks 0..device maximum, and at most the protocol's safety.q_max
    controller: bool = False  # names a controller the protocol defines
    required: bool = False  # the YAML must give it (the schema says so)
    absent: str | None = None  # no default, not required: what the missing-key message adds
    items: Mapping[str, JSON] | None = None  # an item schema the types cannot express
    # a device setting is declared as a Param of its own (HandKind.settings): its key in the
    # rig profile and its value when the profile leaves it out
    name: str = ""
    default: JSON = None


@dataclass(frozen=True, slots=True, kw_only=True)
class PhaseSpec:
    """The base of every built spec: the phase's ``name`` and its ``kind``."""

    name: str
    kind: str


@dataclass(frozen=True, slots=True)
class Declared:
    """One declared field: its name, its type (``Annotated`` stripped) and its Param."""

    name: str
    hint: object
    param: Param
    default: object  # dataclasses.MISSING when the field has none

    @property
    def has_default(self) -> bool:
        return self.default is not dataclasses.MISSING


def _strip(hint: object) -> tuple[object, Param]:
    if get_origin(hint) is Annotated:
        base, *extra = get_args(hint)
        found = [m for m in extra if isinstance(m, Param)]
        return base, (found[0] if found else Param())
    return hint, Param()


_DECLARED: dict[type, tuple[Declared, ...]] = {}


def declared(spec: type) -> tuple[Declared, ...]:
    """The declared fields of a spec dataclass (``name`` and ``kind`` left out)."""
    if spec in _DECLARED:
        return _DECLARED[spec]
    if not dataclasses.is_dataclass(spec):
        return ()
    hints = typing.get_type_hints(spec, include_extras=True)
    out = []
    for f in dataclasses.fields(spec):
        if f.name in ("name", "kind"):
            continue
        base, prm = _strip(hints[f.name])
        default: object = f.default
        if f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        out.append(Declared(f.name, base, prm, default))
    _DECLARED[spec] = tuple(out)
    return _DECLARED[spec]


def is_declared(spec: object) -> bool:
    """Whether ``spec`` is a dataclass whose fields declare their parameters (``Annotated``
    with a :class:`Param`); a kind whose spec is not writes its schema itself."""
    if not (isinstance(spec, type) and dataclasses.is_dataclass(spec)):
        return False
    return any(get_origin(h) is Annotated and any(isinstance(m, Param) for m in get_args(h))
               for h in typing.get_type_hints(spec, include_extras=True).values())


def _optional(hint: object) -> object | None:
    """``X`` for ``X | None``, else None."""
    if get_origin(hint) in (Union, types.UnionType):
        rest: list[object] = [a for a in get_args(hint) if a is not type(None)]
        if len(rest) == 1 and len(get_args(hint)) == 2:
            return rest[0]
    return None


def _item(hint: object) -> object | None:
    """``X`` for ``tuple[X, ...]``, else None."""
    if get_origin(hint) is tuple:
        args: tuple[object, ...] = get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return args[0]
    return None


def to_json(value: object) -> JSON:
    """A default as YAML would give it: tuples as lists, dataclasses as mappings."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_json(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple | list):
        return [to_json(v) for v in value]
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise TypeError(f"a default of type {type(value).__name__} cannot be written in YAML")


_TYPES: dict[object, str] = {bool: "boolean", int: "integer", float: "number", str: "string"}


def _scalar(hint: object, prm: Param) -> Schema:
    s: Schema = {}
    if get_origin(hint) is Literal:
        s["enum"] = list(get_args(hint))
    elif dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return fragment_of(hint, prm.help)
    elif hint in _TYPES:
        s["type"] = _TYPES[hint]
    else:
        raise TypeError(f"no JSON Schema for a parameter of type {hint!r}")
    if prm.controller:
        s.update(CONTROLLER_NAME)
    if prm.help:
        s["description"] = f"{prm.help} ({prm.unit})" if prm.unit else prm.help
    if prm.closure:
        s.update(minimum=0, maximum=DEVICE_Q_MAX)
    for key, v in (("minimum", prm.minimum), ("maximum", prm.maximum),
                   ("exclusiveMinimum", prm.above), ("minLength", prm.min_length)):
        if v is not None:
            s[key] = v
    return s


def schema_of(d: Declared) -> Schema:
    """The JSON Schema fragment of one declared field."""
    hint, prm = d.hint, d.param
    inner = _optional(hint)
    item = _item(inner if inner is not None else hint)
    if item is not None:
        s: Schema = {"type": "array",
                     "items": dict(prm.items) if prm.items is not None else _scalar(item, prm)}
        if prm.min_items is not None:
            s["minItems"] = prm.min_items
        if prm.max_items is not None:
            s["maxItems"] = prm.max_items
    elif inner is not None:
        s = _scalar(inner, prm)
        if isinstance(s.get("type"), str):
            s["type"] = [s["type"], "null"]
    else:
        s = _scalar(hint, prm)
    if d.has_default and d.default is not None:
        s["default"] = to_json(d.default)
    return s


def fragment_of(spec: type, help: str = "") -> Schema:
    """A nested spec dataclass as one JSON Schema object."""
    fields = declared(spec)
    s: Schema = {"type": "object", "description": help,
                 "properties": {d.name: schema_of(d) for d in fields},
                 "additionalProperties": False}
    required = [d.name for d in fields if d.param.required]
    if required:
        s["required"] = required
    return s


def defaults_of(spec: type) -> dict[str, JSON]:
    """The defaults a phase's YAML is merged onto (nested specs: their own, from ``{}``)."""
    out: dict[str, JSON] = {}
    for d in declared(spec):
        if d.has_default:
            out[d.name] = to_json(d.default)
        elif dataclasses.is_dataclass(d.hint):
            out[d.name] = {}
    return out


def convert(hint: object, value: JSON) -> object:
    """A validated YAML value as the field's type: float, int, tuple, nested spec..."""
    hint = _strip(hint)[0]
    inner = _optional(hint)
    if inner is not None:
        return None if value is None else convert(inner, value)
    item = _item(hint)
    if item is not None:
        assert isinstance(value, Sequence) and not isinstance(value, str)
        return tuple(convert(item, v) for v in value)
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        assert isinstance(value, Mapping)
        return build_spec(hint, {**defaults_of(hint), **value})
    if hint is float and isinstance(value, int | float):
        return float(value)
    if hint is int and isinstance(value, int | float):
        return int(value)
    return value


def build_spec(spec: type, values: Mapping[str, JSON]) -> object:
    """The spec dataclass from the defaults merged with the YAML (``name``, ``kind`` given)."""
    hints = typing.get_type_hints(spec, include_extras=True)
    kwargs = {f.name: convert(hints[f.name], values[f.name])
              for f in dataclasses.fields(spec) if f.name in values}
    return spec(**kwargs)
