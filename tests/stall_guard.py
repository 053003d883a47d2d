"""The ``stall_guard`` mark: a wall-clock test is rerun only when the host stalled under it.

Some tests hold the software to wall-clock budgets (the 20 ms emergency path, 100 ms of data
lost on SIGKILL). On a shared VM the whole machine sometimes freezes for tens of milliseconds,
and such a freeze can break a budget that the code meets. A blind retry would also hide a real
regression, so a marked test gets its own stall probe: a thread that sleeps 1 ms at a time and
time-stamps every wake-up. A gap over 10 ms between two wake-ups is a stall (a thread that
asks for 1 ms and gets more than 10 ms was not run by the host).

- the test passes: nothing happens;
- it fails, and its probe saw a stall during that attempt: it runs again (at most
  ``MAX_RERUNS`` times), and the stall and the rerun are printed;
- it fails without a stall: it fails, and the output says no stall was seen.

Only a failure of the test itself (the call) is rerun; a failing fixture setup or teardown is
reported as it is. The hooks are imported into tests/conftest.py.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import pytest
from _pytest.reports import TestReport
from _pytest.runner import runtestprotocol

MARK = "stall_guard"
PROBE_PERIOD_S = 0.001
STALL_GAP_S = 0.010
MAX_RERUNS = 2


@dataclass
class StallProbe:
    """A thread that sleeps ``period_s`` at a time and keeps every gap over ``gap_s``
    between two wake-ups as ``(seconds since start, gap in seconds)``."""

    period_s: float = PROBE_PERIOD_S
    gap_s: float = STALL_GAP_S
    clock: Callable[[], float] = time.monotonic
    stalls: list[tuple[float, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="stall probe", daemon=True)
        self._t0 = 0.0  # set on entry

    def _run(self) -> None:
        last = self._t0
        # Event.wait is the 1 ms sleep: it also ends the thread at once when stopped
        while not self._stop.wait(self.period_s):
            now = self.clock()
            if now - last > self.gap_s:
                self.stalls.append((last - self._t0, now - last))
            last = now

    def __enter__(self) -> StallProbe:
        global _RUNNING
        self._t0 = self.clock()
        self._thread.start()
        _RUNNING = self
        return self

    def __exit__(self, *exc: object) -> None:
        global _RUNNING
        _RUNNING = None
        self._stop.set()
        self._thread.join()

    def inject(self, gap_s: float) -> None:
        """Record a stall of ``gap_s`` now (tests of the guard itself)."""
        self.stalls.append((self.clock() - self._t0, gap_s))

    def describe(self) -> str:
        """The stalls in words: how many, the longest and when."""
        if not self.stalls:
            return (f"no host stall seen (no gap over {self.gap_s * 1e3:.0f} ms between "
                    f"{self.period_s * 1e3:.0f} ms sleeps)")
        at, gap = max(self.stalls, key=lambda s: s[1])
        return (f"host stalled {len(self.stalls)}x (longest {gap * 1e3:.1f} ms, "
                f"{at:.3f} s into the attempt)")


class InjectedOnlyProbe(StallProbe):
    """A probe that sees only injected stalls: the guard's own tests, on a host whose real
    stalls would otherwise decide for them."""

    def _run(self) -> None:
        self._stop.wait()


_RUNNING: StallProbe | None = None
PROBE: type[StallProbe] = StallProbe  # the guard's own tests swap in InjectedOnlyProbe


def inject_stall(gap_s: float) -> None:
    """Make the probe of the running guarded test record a stall of ``gap_s`` now."""
    if _RUNNING is None:
        raise RuntimeError("inject_stall() outside a stall_guard test")
    _RUNNING.inject(gap_s)


def _say(item: pytest.Item, text: str) -> None:
    reporter = item.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        if reporter._tw.width_of_current_line:  # after a row of progress letters
            reporter._tw.line()
        reporter.write_line(f"stall_guard: {item.nodeid}: {text}")


def _call_failed(reports: list[TestReport]) -> bool:
    return any(r.when == "call" and r.failed for r in reports)


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> bool | None:
    """Run a ``stall_guard`` test with its probe; rerun it only after a stalled failure."""
    if item.get_closest_marker(MARK) is None:
        return None
    ihook = item.ihook
    ihook.pytest_runtest_logstart(nodeid=item.nodeid, location=item.location)
    for attempt in range(MAX_RERUNS + 1):
        with PROBE() as probe:
            reports = runtestprotocol(item, nextitem=nextitem, log=False)
        failed = _call_failed(reports)
        note = probe.describe()
        if failed and probe.stalls and attempt < MAX_RERUNS:
            for report in reports:
                if report.when == "call":
                    report.outcome = "rerun"  # type: ignore[assignment]
                    report.sections.append((MARK, f"{note}: rerun {attempt + 1}"))
                    ihook.pytest_runtest_logreport(report=report)
            _say(item, f"failed while the {note}; rerun {attempt + 1} of {MAX_RERUNS}")
            continue
        for report in reports:
            if failed and report.when == "call":
                verdict = "no rerun: it failed on a quiet host" if not probe.stalls else (
                    f"no rerun left after {MAX_RERUNS}")
                report.sections.append((MARK, f"{note}; {verdict}"))
            ihook.pytest_runtest_logreport(report=report)
        if failed:
            _say(item, f"failed; {note}" + ("" if probe.stalls else ": not rerun"))
        break
    ihook.pytest_runtest_logfinish(nodeid=item.nodeid, location=item.location)
    return True


def pytest_report_teststatus(report: TestReport) -> tuple[str, str, tuple[str, dict]] | None:
    """Show a stalled attempt as ``R`` / ``RERUN`` and count it under "rerun"."""
    if report.outcome == "rerun":
        return "rerun", "R", ("RERUN", {"yellow": True})
    return None


def pytest_configure(config: pytest.Config) -> None:
    """Declare the mark (``--strict-markers`` safe)."""
    config.addinivalue_line(
        "markers", f"{MARK}: a wall-clock test, rerun (at most {MAX_RERUNS}x) only when its "
        "stall probe saw the host stall during the failed attempt")
