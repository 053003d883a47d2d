"""The report sections a phase kind adds about its own trials (``PhaseKind.report``), so an
experiment from a plug-in package gets its analysis without a change to the core.

A kind's ``report`` is the kind's own code (often a plug-in's) reading files the core did not
parse in full: when it raises, that is bad input named by kind, package and file, never a
traceback; under ``--keep-going`` the section is skipped with the reason."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from orchestrator.analysis.errors import AnalysisInputError

if TYPE_CHECKING:
    from orchestrator.protocol.registry import Registry

#: how many files a message names before "and N more"
NAMED_FILES = 3


def _fails(kind: Any, trials: Sequence[Any]) -> bool:
    try:
        list(kind.report(trials))
    except Exception:  # noqa: BLE001 - any failure of the kind's code is the answer sought
        return True
    return False


def report_error(name: str, kind: Any, trials: Sequence[Any], exc: Exception, hint: str
                 ) -> AnalysisInputError:
    """One line naming the kind, its package and the file(s) its report failed on, then
    ``hint``: each trial alone is asked again, so the message names the culprits when they
    fail alone."""
    bad = [t for t in trials if _fails(kind, [t])] or list(trials)
    more = [str(t.path) for t in bad[1:NAMED_FILES]]
    if len(bad) > NAMED_FILES:
        more.append(f"{len(bad) - NAMED_FILES} more")
    why = " ".join(f"{type(exc).__name__}: {exc}".split())[:160]
    return AnalysisInputError(
        bad[0].path, None,
        f"phase kind '{name}' (package '{getattr(kind, 'package', 'unknown')}') cannot report "
        f"on this file{' (and ' + ', '.join(more) + ')' if more else ''}: {why}; {hint}")


def add_kind_sections(trials: Sequence[Any], summary: dict[str, Any],
                      tables: dict[str, list[dict[str, Any]]], keep_going: bool = False,
                      reg: Registry | None = None) -> None:
    """Ask every registered kind about its trials; keep its sections in ``summary["sections"]``
    and its tables beside the others. A report that raises is refused (AnalysisInputError),
    or with ``keep_going`` listed in ``summary["skipped_sections"]`` and under absent."""
    from orchestrator.protocol.registry import or_installed

    by_kind: dict[str, list[Any]] = {}
    for t in trials:
        by_kind.setdefault(t.kind, []).append(t)
    for name, kind in or_installed(reg).phases.items():
        if name not in by_kind:
            continue
        try:
            found = list(kind.report(by_kind[name]))
        except Exception as exc:  # noqa: BLE001 - the kind's own code: any error is its input's
            if not keep_going:
                raise report_error(name, kind, by_kind[name], exc, "fix the file or the "
                                   "package, or pass --keep-going to skip the section") from None
            error = report_error(name, kind, by_kind[name], exc, "fix the file or the package")
            summary.setdefault("skipped_sections", []).append(
                {"kind": name, "package": getattr(kind, "package", "unknown"),
                 "file": str(error.path), "reason": error.detail})
            summary.setdefault("absent", {})[f"phase kind '{name}'"] = (
                f"its section was skipped (--keep-going): {error}")
            continue
        for section in found:
            summary.setdefault("sections", []).append(
                {"kind": name, "title": section.title, "lines": list(section.lines),
                 "tables": list(section.tables or {})})
            tables.update({k: [dict(r) for r in rows]
                           for k, rows in (section.tables or {}).items()})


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
