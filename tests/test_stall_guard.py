"""The stall guard reruns a failed wall-clock test only when the host really stalled under it.

The guarded tests run in a pytest of their own (a subprocess), so their failures are data
here; their probe sees only the stalls they inject, since this shared host stalls on its own.
The probe itself is checked against a real freeze: the process stops itself (SIGSTOP) and a
helper wakes it (SIGCONT) 60 ms later, as a frozen VM does.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from tests.stall_guard import MAX_RERUNS, StallProbe

ROOT = Path(__file__).resolve().parent.parent

GUARDED = '''
import os
from pathlib import Path

import pytest

from tests.stall_guard import inject_stall

ATTEMPTS = Path(os.environ["ATTEMPTS_DIR"])


def count(name):
    path = ATTEMPTS / name
    n = int(path.read_text()) + 1 if path.exists() else 1
    path.write_text(str(n))
    return n


@pytest.mark.stall_guard
def test_fails_on_a_quiet_host():
    count("quiet")
    assert False, "a real regression"


@pytest.mark.stall_guard
def test_fails_once_during_a_stall_then_passes():
    if count("once") == 1:
        inject_stall(0.06)
        assert False, "budget broken while the host was frozen"


@pytest.mark.stall_guard
def test_stalls_and_fails_every_time():
    count("always")
    inject_stall(0.06)
    assert False, "still broken"


@pytest.mark.stall_guard
def test_passes():
    count("passes")


def test_unguarded_fails_after_a_stall():
    count("unguarded")
    assert False
'''


@pytest.fixture(scope="module")
def guarded_run(tmp_path_factory) -> tuple[str, Path]:
    """Run GUARDED under the guard; (its output, the folder of attempt counters)."""
    work = tmp_path_factory.mktemp("stall_guard")
    (work / "attempts").mkdir()
    (work / "test_guarded.py").write_text(GUARDED)
    (work / "conftest.py").write_text(textwrap.dedent('''
        from tests import stall_guard
        from tests.stall_guard import (  # noqa: F401
            pytest_configure, pytest_report_teststatus, pytest_runtest_protocol)

        stall_guard.PROBE = stall_guard.InjectedOnlyProbe  # this host's own stalls stay out
    '''))
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-rA", "-o", "addopts=",
         "--rootdir", str(work), str(work / "test_guarded.py")],
        capture_output=True, text=True, timeout=120, cwd=work,
        env={"PYTHONPATH": str(ROOT), "ATTEMPTS_DIR": str(work / "attempts"),
             "PATH": "/usr/bin:/bin"},
    )
    return done.stdout + done.stderr, work / "attempts"


def attempts(folder: Path, name: str) -> int:
    return int((folder / name).read_text())


def test_a_failure_without_a_stall_is_not_rerun(guarded_run):
    out, folder = guarded_run
    assert attempts(folder, "quiet") == 1
    assert re.search(r"FAILED .*test_fails_on_a_quiet_host", out)
    assert re.search(r"test_fails_on_a_quiet_host: failed; no host stall seen.*not rerun", out)


def test_a_failure_during_a_stall_is_rerun_once_and_the_stall_is_printed(guarded_run):
    out, folder = guarded_run
    assert attempts(folder, "once") == 2
    assert re.search(r"PASSED .*test_fails_once_during_a_stall_then_passes", out)
    line = re.search(r"test_fails_once_during_a_stall_then_passes: failed while the host "
                     r"stalled \d+x \(longest (\d+\.\d) ms.*rerun 1 of", out)
    assert line and float(line.group(1)) >= 40.0


def test_reruns_are_bounded_and_a_test_that_keeps_failing_fails(guarded_run):
    out, folder = guarded_run
    assert attempts(folder, "always") == 1 + MAX_RERUNS
    assert re.search(r"FAILED .*test_stalls_and_fails_every_time", out)


def test_passing_and_unguarded_tests_run_once(guarded_run):
    out, folder = guarded_run
    assert attempts(folder, "passes") == 1
    assert attempts(folder, "unguarded") == 1
    assert re.search(r"3 failed, 2 passed, 3 rerun", out), out[-800:]


def test_the_probe_sees_a_real_60_ms_freeze_of_the_process():
    if sys.platform != "linux":
        pytest.skip("SIGSTOP/SIGCONT and sh: Linux")
    with StallProbe() as probe:
        pid = os.getpid()  # woken again later too, in case the first SIGCONT came too early
        helper = subprocess.Popen(["sh", "-c", f"sleep 0.06; kill -CONT {pid}; sleep 0.5; "
                                   f"kill -CONT {pid}; sleep 2; kill -CONT {pid}"])
        os.kill(pid, signal.SIGSTOP)
        time.sleep(0.01)  # let the probe wake once after the freeze
    helper.kill()
    helper.wait(10)
    assert max(gap for _, gap in probe.stalls) >= 0.05


def test_the_probe_counts_a_gap_over_10_ms_between_wake_ups_and_nothing_shorter():
    # the probe's clock: its start, then one reading per 1 ms wake-up (11.5 ms and 9.9 ms gaps)
    times = [0.0, 0.001, 0.002, 0.0135, 0.0145, 0.0244, 0.0254]
    feed = iter(times)
    used = threading.Event()

    def clock() -> float:
        value = next(feed, None)
        if value is None:
            used.set()
            return times[-1]
        return value

    with StallProbe(clock=clock) as probe:
        assert used.wait(5.0)
    assert [(at, round(gap * 1e3, 1)) for at, gap in probe.stalls] == [(0.002, 11.5)]
    assert "stalled 1x (longest 11.5 ms, 0.002 s into the attempt)" in probe.describe()
