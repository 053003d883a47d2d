"""Protocols as data: a YAML file -> a validated, typed, frozen :class:`Protocol`.

Validation happens before any port opens and reports *every* problem, one line each, as
``file:line:col: what is wrong; what is allowed`` (1-based positions from ``yaml.compose``
node marks). Three layers, each catching what the next cannot see:

1. YAML itself (``yamldoc``): syntax, tabs, duplicate keys, alias cycles;
2. the JSON Schema (``schema``, Draft 2020-12): unknown keys, types, ranges — the core keys
   plus every registered phase kind's and controller type's fragment;
3. semantic checks a schema cannot express (``checks``, and each kind's ``check``).

Nothing here touches hardware: the loader never imports ``serial``.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from orchestrator import shipped
from orchestrator.protocol.build import build
from orchestrator.protocol.checks import semantic_problems
from orchestrator.protocol.explain import schema_problems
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
from orchestrator.protocol.schema import json_schema, validator
from orchestrator.spec.problems import Problem, ProtocolError
from orchestrator.spec.yamldoc import Doc
from orchestrator.spec.yamlfile import UnreadableFile, analyse, read_text

if TYPE_CHECKING:
    from orchestrator.protocol.registry import Registry

__all__ = [
    "CORE_DEFAULTS", "CalibrationSpec", "ControllerSpec", "FsrSpec", "HandPortSpec",
    "HardwareSpec", "Problem", "Protocol", "ProtocolError", "SafetySpec", "SensorPortSpec",
    "json_schema", "load_protocol", "parse_text", "validate_text",
]



def _analyse(text: str, filename: str,
             reg: Registry) -> tuple[list[Problem], dict[str, Any] | None]:
    """Every problem in ``text``, and the normalised data when there are none."""
    def checks(doc: Doc, data: Any) -> list[Problem]:
        return [*schema_problems(doc, data, validator(reg)), *semantic_problems(doc, data, reg)]

    problems, data, _doc = analyse(text, filename, checks,
                                   "a mapping with at least name: and phases:")
    return problems, data


def validate_text(text: str, filename: str, registry: Registry | None = None) -> list[Problem]:
    """Every problem in a protocol's text (empty when it is valid). Never raises for bad text.
    ``registry``: the kinds and controller types to check against (left out: the installed)."""
    from orchestrator.protocol.registry import or_installed

    return _analyse(text, filename, or_installed(registry))[0]


def parse_text(text: str, filename: str = "<protocol>", path: Path | None = None,
               registry: Registry | None = None) -> Protocol:
    """A Protocol from text (raises ProtocolError); ``path`` defaults to ``filename``."""
    from orchestrator.protocol.registry import or_installed

    reg = or_installed(registry)
    problems, data = _analyse(text, filename, reg)
    if problems or data is None:
        raise ProtocolError(problems)
    sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
    return build(data, Path(path if path is not None else filename), text, sha, reg)


def load_protocol(path: str | Path, registry: Registry | None = None) -> Protocol:
    """Read, validate and type a protocol file; raises ProtocolError. Never opens a port.
    Each phase's kind is resolved here, once, from ``registry`` (left out: the installed
    plug-ins'), and the Protocol carries it (``Protocol.kind_of``)."""
    from orchestrator.protocol.registry import or_installed

    reg = or_installed(registry)
    p = shipped.resolve(path)  # a bare name such as user_study: the shipped protocol
    name = str(p)
    try:
        text, raw = read_text(p, "a readable YAML file, or a shipped protocol's name "
                                 "(`handshake protocols` lists them)" + shipped.missing_hint(p))
    except UnreadableFile as exc:
        raise ProtocolError([exc.problem]) from None
    problems, data = _analyse(text, name, reg)
    if problems or data is None:
        raise ProtocolError(problems)
    return build(data, p, text, hashlib.sha256(raw).hexdigest(), reg)
