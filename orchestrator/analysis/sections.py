"""The report sections a phase kind adds about its own trials (``PhaseKind.report``), so an
experiment from a plug-in package gets its analysis without a change to the core."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any


def add_kind_sections(trials: Sequence[Any], summary: dict[str, Any],
                      tables: dict[str, list[dict[str, Any]]]) -> None:
    """Ask every registered kind about its trials; keep its sections in ``summary["sections"]``
    and its tables beside the others."""
    from orchestrator.registry import registry

    by_kind: dict[str, list[Any]] = {}
    for t in trials:
        by_kind.setdefault(t.kind, []).append(t)
    for name, kind in registry().phases.items():
        if name not in by_kind:
            continue
        for section in kind.report(by_kind[name]):
            summary.setdefault("sections", []).append(
                {"kind": name, "title": section.title, "lines": list(section.lines),
                 "tables": list(section.tables or {})})
            tables.update(section.tables or {})


def markdown(summary: dict[str, Any], tables: dict[str, list[dict[str, Any]]],
             table: Callable[[list[dict[str, Any]]], str]) -> list[str]:
    """The sections as report.md parts."""
    parts: list[str] = []
    for sec in summary.get("sections", []):
        parts.append(f"\n## {sec['title']}\n\n")
        parts += [f"{line}\n" for line in sec["lines"]]
        for name in sec["tables"][:1]:  # the first table is the summary; the rest are linked
            parts.append(table(tables[name]))
    return parts
