"""The type of a value read from a YAML protocol (or written to JSON): what a controller
type's build and a phase kind's checks receive, typed without ``Any``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TypeAlias

JSON: TypeAlias = None | bool | int | float | str | Sequence["JSON"] | Mapping[str, "JSON"]
