"""The population file (``protocols/simulation/population.yaml``): read once per path, with
one clear error when it cannot be used. Kept apart from the model so the participant can read
the shipped questionnaire table without importing the model that draws participants."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import yaml

from orchestrator import shipped

DEFAULT_PATH = shipped.population_path()  # package data: found from a wheel too


class PopulationError(ValueError):
    """A population file that cannot be used (what is wrong, and where)."""


@functools.lru_cache(maxsize=8)
def _load_cached(path: str) -> dict[str, Any]:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise PopulationError(f"{path}: cannot read the population file ({exc.strerror})") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise PopulationError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise PopulationError(f"{path}: expected a mapping of population parameters")
    for section in ("hand", "grip", "fluctuation", "rhythm", "delay", "palm", "likert"):
        if not isinstance(data.get(section), dict):
            raise PopulationError(f"{path}: missing section {section!r}")
    return data


def load(path: str | Path | None = None) -> dict[str, Any]:
    """The population parameters (the shipped file by default); cached per path."""
    return _load_cached(str(Path(path) if path is not None else DEFAULT_PATH))
