"""docs/simulation.md's defaults table says what protocols/simulation/population.yaml holds:
every number a row gives is in the file under the row's parameters, and every parameter of a
distribution (or a plain number) the row names is in the row, so the two cannot drift."""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from orchestrator.simulation import population

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "simulation.md"
_NUMBER = re.compile(r"\d+(?:\.\d+)?")
_CLIPS = ("min", "max")


def _rows() -> list[tuple[str, list[str], str]]:
    """(section, keys, default cell) of each row of the defaults table."""
    text = DOC.read_text(encoding="utf-8")
    section = text.split("## The defaults, against the thesis", 1)[1].split("\n#", 1)[0]
    rows = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        names = re.findall(r"`([^`]+)`", cells[0]) if len(cells) >= 3 else []
        if names and "." in names[0]:
            head, first = names[0].split(".", 1)
            rows.append((head, [first, *names[1:]], cells[1]))
    return rows


def _leaves(value: Any, skip: tuple[str, ...] = ()) -> Iterator[float]:
    if isinstance(value, bool):
        return
    if isinstance(value, int | float):
        yield float(value)
    elif isinstance(value, dict):
        for k, v in value.items():
            if k not in skip:
                yield from _leaves(v, skip)
    elif isinstance(value, list | tuple):
        for v in value:
            yield from _leaves(v, skip)


def _required(value: Any) -> list[float]:
    """What the row must state: a plain number, or a distribution's parameters (not its
    clipping bounds); a table (q0 per hand size, the Likert means) may be summarised."""
    if isinstance(value, int | float):
        return [float(value)]
    if isinstance(value, dict) and {"mean", "median", "low"} & set(value):
        return list(_leaves(value, _CLIPS))
    return []


def _stated(cell: str) -> list[float]:
    """The numbers of a cell, in the file's units (a cell in ms gives all its numbers in ms)."""
    unit = 1000.0 if re.search(r"\bms\b", cell) else 1.0
    return [float(n) / unit for n in _NUMBER.findall(cell)]


def _among(x: float, values: list[float]) -> bool:
    return any(math.isclose(x, v, rel_tol=1e-9, abs_tol=1e-12) for v in values)


ROWS = _rows()


def test_the_defaults_table_has_its_rows():
    assert len(ROWS) >= 15, f"only {len(ROWS)} rows parsed from {DOC}"


@pytest.mark.parametrize("section, keys, cell", ROWS,
                         ids=[f"{section}.{keys[0]}" for section, keys, _ in ROWS])
def test_the_defaults_table_row_matches_the_population_file(section, keys, cell):
    pop = population.load()
    assert section in pop, f"docs/simulation.md names section {section!r}, not in the file"
    specs = {}
    for key in keys:
        assert key in pop[section], f"docs/simulation.md names {section}.{key}, not in the file"
        specs[key] = pop[section][key]
    in_file = [x for spec in specs.values() for x in _leaves(spec)]
    stated = _stated(cell)
    extra = [x for x in stated if not _among(x, in_file)]
    assert not extra, f"{section}.{keys}: the docs give {extra}, the file has {in_file}"
    missing = [x for spec in specs.values() for x in _required(spec) if not _among(x, stated)]
    assert not missing, f"{section}.{keys}: the file has {missing}, the docs say {cell!r}"
    for key, spec in specs.items():
        if isinstance(spec, dict) and "median" in spec:
            assert "log-normal" in cell, f"{section}.{key} is log-normal; the docs say {cell!r}"
