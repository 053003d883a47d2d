"""``handshake doctor``: a pre-flight check of the rig PC, one line per check.

Each check returns ``Check`` lines: ✓ fine, ⚠ works but worse than it should, ✗ a run would
fail or miss its timing (with how to fix it). ``host.Host`` holds every fact the checks read
(sysfs and /proc roots, limits, capabilities, groups), so tests pass a fake host.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

OK, WARN, FAIL = "ok", "warn", "fail"
MARKS = {OK: "✓", WARN: "⚠", FAIL: "✗"}


@dataclass(frozen=True, slots=True)
class Check:
    """One line of the doctor's report."""

    name: str
    status: str  # OK, WARN or FAIL
    detail: str
    fix: str | None = None

    def line(self) -> str:
        """``✗ name: detail -- fix``."""
        fix = f" -- fix: {self.fix}" if self.fix and self.status != OK else ""
        return f"{MARKS[self.status]} {self.name}: {self.detail}{fix}"

    def as_dict(self) -> dict[str, str | None]:
        """For ``--json`` and the manifest."""
        return asdict(self)


def failures(checks: list[Check]) -> list[Check]:
    """The ✗ lines."""
    return [c for c in checks if c.status == FAIL]
