"""Plug-in code cannot hang or crash ``study power`` (the fast path). A plug-in kind's handler
hook or ``operate``, or a plug-in controller's ``step``, that raises, returns what its hook may
not, or never returns ends the command with one line naming the package, the hook and the
file:line, no traceback, exit 1, and a stuck call is caught within its wall-clock bound, in a
worker process as in the serial path. Ctrl-C and SIGTERM end it within 1 s, in one line, with
no traceback from the pool's workers."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.plugin_dists import ROOT, handshake, hostile_site

CONTROLLER = """\
name: hostile_power
safety: {{sensor_watchdog_s: {watchdog}}}
controllers:
  H: {{type: hostile, behaviour: {behaviour}}}
  C2: {{type: preset, preset: C2}}
phases:
  - {{kind: calibrate_q0, mode: hand_size, hand_size: 3}}
  - {{kind: user_study, controllers: [C2, H], repetitions: 1, order: fixed, max_trial_s: 30}}
"""
KIND = """\
name: hostile_study
phases:
  - {{kind: calibrate_q0, mode: hand_size, hand_size: 3}}
  - {{kind: hostile_study, hook: {hook}, does: {does}, controllers: [C2, C3], repetitions: 1,
     order: fixed}}
"""
H = "controller H (type 'hostile' from hostile-lab 1.0)"
K = "phase kind 'hostile_study' (from hostile-study 0.3)"


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return hostile_site(tmp_path_factory.mktemp("site"), "hostile-study", "hostile_study",
                        "hostile_study", "0.3")


def _power(protocol: Path, effect: str, jobs: int) -> list[str]:
    return ["study", "power", str(protocol), "--participants", "3", "--studies", "2",
            "--effect", effect, "-j", str(jobs), "--quiet"]


def _one_line(proc: subprocess.CompletedProcess[str], code: int = 1) -> str:
    assert proc.returncode == code, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("handshake study power: "), lines
    return lines[0].removeprefix("handshake study power: ")


def _stuck_s(line: str) -> float:
    return float(line.split(" for ")[1].split(" s")[0])


@pytest.mark.parametrize(("behaviour", "jobs", "expected"), [
    ("raises", 2, f"{H} raised RuntimeError in step at hostile_controller.py:"),
    ("nan", 1, f"{H} returned F_r = nan; allowed: 0 to 80 N (returned by "
               "hostile_controller.py:"),
    ("spins", 2, f"{H} stuck in step for 0."),
    ("blocks", 1, f"{H} stuck in step for 0."),
], ids=["raises-in-a-worker", "returns-nan", "spins-in-a-worker", "blocks-in-time-sleep"])
def test_a_plugin_controller_that_raises_returns_garbage_or_hangs_ends_study_power_in_one_line(
    behaviour: str, jobs: int, expected: str, site: Path, tmp_path: Path
) -> None:
    protocol = tmp_path / "hostile.yaml"
    protocol.write_text(CONTROLLER.format(watchdog=0.25, behaviour=behaviour))
    line = _one_line(handshake(_power(protocol, "F_h:C2-H", jobs), pythonpath=site))
    assert line.startswith(expected), line
    assert "hostile_controller.py:" in line
    if "stuck" in expected:  # caught within its bound: 0.25 s per call, polled every 1/4 of it
        assert "at hostile_controller.py:" in line and 0.25 <= _stuck_s(line) < 0.4, line


@pytest.mark.parametrize(("hook", "does", "jobs", "expected"), [
    ("on_tick", "raises", 2, f"{K} raised ValueError in on_tick at hostile_study.py:"),
    ("start", "garbage", 1, f"{K} returned 42 from start; allowed: a control mode"),
    ("on_event", "garbage", 1, f"{K} returned 42 from on_event; allowed: None or a trigger"),
    ("operate", "raises", 1, f"{K} raised ValueError in operate at hostile_study.py:"),
    ("on_tick", "spins", 2, f"{K} stuck in on_tick for 0."),
    ("operate", "blocks", 1, f"{K} stuck in operate for 0."),
], ids=["on_tick-raises-in-a-worker", "start-returns-42", "on_event-returns-42",
        "operate-raises", "on_tick-spins-in-a-worker", "operate-blocks"])
def test_a_plugin_kind_whose_handler_or_operate_misbehaves_ends_study_power_in_one_line(
    hook: str, does: str, jobs: int, expected: str, site: Path, tmp_path: Path
) -> None:
    protocol = tmp_path / "hostile.yaml"
    protocol.write_text(KIND.format(hook=hook, does=does))
    line = _one_line(handshake(_power(protocol, "F_h:C2-C3", jobs), pythonpath=site))
    assert line.startswith(expected), line
    assert "hostile_study.py:" in line
    if "stuck" in expected:
        assert 0.25 <= _stuck_s(line) < 0.4, line


@pytest.mark.parametrize(("signum", "jobs"), [(signal.SIGINT, 2), (signal.SIGTERM, 1)],
                         ids=["ctrl-c-with-workers", "sigterm-serial"])
def test_ctrl_c_and_sigterm_end_study_power_stuck_in_plugin_code_within_a_second(
    signum: int, jobs: int, site: Path, tmp_path: Path
) -> None:
    # a 1 s call bound: the signal, sent as soon as the plug-in is stuck, must win
    protocol = tmp_path / "hostile.yaml"
    protocol.write_text(CONTROLLER.format(watchdog=1, behaviour="spins"))
    mark = tmp_path / "stuck"
    env = dict(os.environ, HOSTILE_MARK=str(mark),
               PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator",
                             *_power(protocol, "F_h:C2-H", jobs)], cwd=ROOT, env=env,
                            text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not mark.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    assert mark.exists(), proc.communicate(timeout=5)
    sent = time.monotonic()
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=30)
    took = time.monotonic() - sent
    name = "Ctrl-C" if signum == signal.SIGINT else "SIGTERM"
    line = _one_line(subprocess.CompletedProcess([], proc.returncode, out, err), 130)
    assert line == f"interrupted ({name})"
    assert took < 1.0, f"{took:.2f} s from {name} to exit"
