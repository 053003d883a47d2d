"""A rig profile read and checked: :class:`RigProfile`, its devices, calibration and safety
bounds, each value's place in the file (``at``), or every problem at ``file:line:col``."""

from __future__ import annotations

import datetime
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator import shipped
from orchestrator.protocol.explain import schema_problems
from orchestrator.rigfile.schema import rig_validator
from orchestrator.spec.problems import Problem, ProtocolError
from orchestrator.spec.yamldoc import Doc, Path_
from orchestrator.spec.yamlfile import UnreadableFile, analyse, read_text

FITS = ("sensor_model", "force_map", "q0_by_hand_size")
ALLOWED_EMPTY = "a mapping with at least name: and devices: (see docs/rig.md)"


class RigError(ProtocolError):
    """A rig profile is not valid; ``problems`` lists every problem, one per line."""


@dataclass(frozen=True, slots=True)
class Device:
    """One device of the rig: its driver's name, its port and the driver's settings."""

    driver: str
    port: str
    settings: dict[str, Any]


@dataclass(frozen=True)
class RigProfile:
    """A validated rig profile, with its exact text and hash for the session manifest."""

    name: str
    path: Path
    shown: str  # the path as messages and the manifest name it (``rigs/sim.yaml`` if shipped)
    text: str
    sha256: str
    data: dict[str, Any]
    doc: Doc

    @property
    def hand(self) -> Device:
        return _device(self.data["devices"]["hand"])

    @property
    def sensors(self) -> Device:
        return _device(self.data["devices"]["sensors"])

    @property
    def calibration(self) -> dict[str, Any]:
        return dict(self.data.get("calibration") or {})

    @property
    def safety(self) -> dict[str, Any]:
        return dict(self.data.get("safety") or {})

    @property
    def history(self) -> list[dict[str, Any]]:
        return list(self.data.get("history") or [])

    def has(self, path: Path_) -> bool:
        """Whether the file gives the value at ``path``."""
        node: Any = self.data
        for part in path:
            if not isinstance(node, dict) or part not in node:
                return False
            node = node[part]
        return True

    def line(self, path: Path_) -> int:
        return self.doc.locate(path, key=True)[0]

    @property
    def described(self) -> str:
        """How messages name the profile's file: ``the shipped rig 'sim'`` for package data
        (an installed wheel has no ``rigs/`` folder to open), else its path."""
        name = shipped.rig_name_of(self.path)
        return f"the shipped rig '{name}'" if name else self.shown

    @property
    def title(self) -> str:
        """``the shipped rig 'sim'``, or ``rig NAME (path)``."""
        shown = self.described
        return shown if shown != self.shown else f"rig {self.name} ({self.shown})"

    def at(self, path: Path_) -> str:
        """``file:line`` of the key at ``path`` (its nearest given ancestor when absent)."""
        return f"{self.shown}:{self.line(path)}"


def _device(d: dict[str, Any]) -> Device:
    return Device(driver=d["driver"], port=d["port"], settings=dict(d.get("settings") or {}))


def _dates_as_text(x: Any) -> Any:
    """YAML reads an unquoted 2026-12-21 as a date; a source's date is kept as ISO text."""
    if isinstance(x, dict):
        for k, v in x.items():
            x[k] = v.isoformat() if isinstance(v, datetime.date) else _dates_as_text(v)
    elif isinstance(x, list):
        for i, v in enumerate(x):
            x[i] = v.isoformat() if isinstance(v, datetime.date) else _dates_as_text(v)
    return x


def _checks(doc: Doc, data: Any) -> list[Problem]:
    from orchestrator.rigfile.checks import rig_problems

    _dates_as_text(data)
    found = schema_problems(doc, data, rig_validator())
    return found or rig_problems(doc, data)  # the semantic checks read well-typed data


def parse_rig(text: str, filename: str, path: Path | None = None,
              shown: str | None = None) -> RigProfile:
    """A RigProfile from text; raises RigError with every problem."""
    problems, data, doc = analyse(text, filename, _checks, ALLOWED_EMPTY)
    if problems or data is None or doc is None:
        raise RigError(problems)
    return RigProfile(name=data["name"], path=Path(path or filename), shown=shown or filename,
                      text=text, sha256=hashlib.sha256(text.encode("utf-8")).hexdigest(),
                      data=data, doc=doc)


def load_rig(path: str | Path, shown: str | None = None) -> RigProfile:
    """Read and check a rig profile file, or the shipped profile a bare name such as ``sim``
    names; raises RigError. Never opens a port."""
    p = Path(path)
    if not p.exists() and len(p.parts) == 1 and shipped.rig_path(p.name) is not None:
        p = shipped.rig_path(p.name) or p
        shown = shown or f"rigs/{p.name}"
    try:
        text, _raw = read_text(p, "a readable rig profile (YAML; `handshake rig init` writes "
                                  "one), or a shipped rig's name (" + ", ".join(
                                      shipped.rig_names()) + ")" + shipped.missing_hint(p))
    except UnreadableFile as exc:
        raise RigError([exc.problem]) from None
    return parse_rig(text, shown or str(p), p, shown)
