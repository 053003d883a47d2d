"""Which tests run alone (a pytest plug-in, ``-p tests.timing`` in pyproject.toml).

A test module that measures wall-clock time, or drives real-time runs, ptys, emulators in
processes of their own, a terminal or simavr, is marked ``timing``; so is every test with the
``stall_guard`` mark. ``.ci/run`` runs the other tests two at a time (pytest-xdist, one module
per worker) and then these, alone, so a latency bound is never judged on a machine the suite
itself keeps busy. The rule reads each module's text, so a new test module is sorted without
anyone keeping a list.
"""

from __future__ import annotations

import os
import re
from functools import cache
from pathlib import Path

import pytest

# what a module that depends on the wall clock or on other processes' timing says
_WALL_CLOCK = re.compile(
    r"stall_guard|perf_counter|monotonic\(|realtime|latency|lateness|MonotonicClock"
    r"|check_hand|check_sensor|OPEN_BOUND|pty_emulators|serve_pty|openpty|tmux|pexpect"
    r"|simavr|SimulatedArduino")
# a module the patterns catch by a word alone (a test's name, a quoted sample) says so, and why
_NOT_TIMING = re.compile(r"^# not timing: \S", re.M)


@cache
def times_the_wall(path: Path) -> bool:
    """Whether the test module at ``path`` depends on wall-clock timing."""
    try:
        text = path.read_text(encoding="utf-8")
        return _WALL_CLOCK.search(text) is not None and _NOT_TIMING.search(text) is None
    except OSError:  # not a file pytest can read back: keep it alone, to be safe
        return True


def pytest_configure(config: pytest.Config) -> None:
    if os.environ.get("PYTEST_XDIST_WORKER"):
        # an xdist worker is given COLUMNS=80, which the commands read as the user's chosen
        # width (orchestrator/operator/table_console.py), so a table would be cut as on a
        # narrow terminal
        os.environ.pop("COLUMNS", None)
    config.addinivalue_line("markers", "timing: depends on wall-clock timing; run alone "
                                       "(tests/timing.py)")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.get_closest_marker("stall_guard") or times_the_wall(Path(item.path)):
            item.add_marker(pytest.mark.timing)
