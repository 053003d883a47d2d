"""Plug-in code can never hang or crash a run. A controller step or a handler hook that never
returns, takes too long, raises or returns what its hook may not: the hand is opened, the
journal names the package, its version and the place, the run ends with one line, the resume
hint and the session path, and the traceback is in the session's traceback.txt. Ctrl-C and
SIGTERM end a run within 1 s whatever the plug-in code is doing."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from tests.plugin_dists import ROOT, handshake, hostile_site

CONTROLLER = """\
name: hostile
safety: {{sensor_watchdog_s: {watchdog}}}
controllers:
  H: {{type: hostile, behaviour: {behaviour}}}
phases:
  - {{kind: calibrate_q0, mode: hand_size, hand_size: 3}}
  - {{kind: user_study, controllers: [H], repetitions: 1, order: fixed, max_trial_s: 30}}
"""
KIND = """\
name: hostile_kind
phases:
  - {{kind: hostile_hold, hook: {hook}, does: {does}}}
"""
H = "controller H (type 'hostile' from hostile-lab 1.0)"
K = "phase kind 'hostile_hold' (from hostile-kinds 2.3)"


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return hostile_site(tmp_path_factory.mktemp("site"), "hostile-kinds", "hostile_hold",
                        "hostile_kind", "2.3")


def _ended(proc: subprocess.CompletedProcess[str], code: int = 1) -> tuple[Path, dict[str, Any],
                                                                          list[dict[str, Any]]]:
    """The session of a run that ended in one line, the resume hint and the path."""
    assert proc.returncode == code, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    session = Path(proc.stdout.strip().splitlines()[-1])
    lines = proc.stderr.strip().splitlines()
    assert lines[0].startswith("run aborted: ") and len(lines) == 2, lines
    assert lines[1].endswith(f"continue with: handshake resume {session}")
    manifest = json.loads((session / "manifest.json").read_text())
    assert manifest["status"] == "aborted" and manifest["hand_opened"] is True
    journal = [json.loads(x) for x in (session / "journal.jsonl").read_text().splitlines()]
    assert journal[-1]["event"] == "run_ended" and journal[-1]["reason"] == manifest["reason"]
    return session, manifest, journal


def _dry_run(tmp_path: Path, site: Path, text: str, *more: str
             ) -> subprocess.CompletedProcess[str]:
    protocol = tmp_path / "hostile.yaml"
    protocol.write_text(text)
    return handshake(["dry-run", str(protocol), "--participant", "H01", "--sessions",
                      str(tmp_path / "s"), "--quiet", *more], pythonpath=site)


def test_a_step_that_never_returns_on_the_virtual_clock_ends_the_run_and_resume_knows_why(
    site: Path, tmp_path: Path
) -> None:
    proc = _dry_run(tmp_path, site, CONTROLLER.format(watchdog=0.25, behaviour="spins"))
    session, manifest, journal = _ended(proc)
    assert manifest["reason"].startswith(f"{H} stuck in step for 0."), manifest["reason"]
    assert "at hostile_controller.py:" in manifest["reason"]
    events = [e["event"] for e in journal]
    assert "plugin_stalled" in events and "loop_abandoned" in events
    trace = (session / "traceback.txt").read_text()
    assert "Stack of the stuck thread" in trace and "hostile_controller.py" in trace
    again = handshake(["resume", str(session), "--dry-run", "--quiet"], pythonpath=site)
    assert again.returncode == 1 and "Traceback" not in again.stderr, again.stderr
    resumed = json.loads((session / "manifest.json").read_text())["resumes"][0]
    assert resumed["previous_status"] == "aborted"
    assert resumed["previous_reason"] == manifest["reason"]


def test_a_step_past_its_bound_every_tick_is_a_fault_on_the_virtual_clock(
    site: Path, tmp_path: Path
) -> None:
    proc = _dry_run(tmp_path, site, CONTROLLER.format(watchdog=0.25, behaviour="slow"))
    _session, manifest, _journal = _ended(proc)
    assert manifest["reason"].startswith(f"{H} stuck in step for 0."), manifest["reason"]
    stuck_s = float(manifest["reason"].split(" for ")[1].split(" s")[0])
    assert 0.25 < stuck_s < 0.4, manifest["reason"]  # caught inside the first 0.4 s call


@pytest.mark.parametrize(("signum", "behaviour"), [(signal.SIGINT, "spins"),
                                                   (signal.SIGTERM, "blocks")],
                         ids=["ctrl-c-pure-python-loop", "sigterm-time-sleep"])
def test_ctrl_c_and_sigterm_end_a_run_stuck_in_plugin_code_within_a_second(
    signum: int, behaviour: str, site: Path, tmp_path: Path
) -> None:
    # a 1 s call bound: the signal, sent at once, must end the run before the watchdog would
    protocol = tmp_path / "hostile.yaml"
    protocol.write_text(CONTROLLER.format(watchdog=1, behaviour=behaviour))
    mark = tmp_path / "stuck"
    env = dict(os.environ, HOSTILE_MARK=str(mark),
               PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "dry-run", str(protocol),
                             "--participant", "H01", "--sessions", str(tmp_path / "s"),
                             "--quiet", "--realtime"], cwd=ROOT, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not mark.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    assert mark.exists(), proc.communicate(timeout=5)
    sent = time.monotonic()
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=30)
    took = time.monotonic() - sent
    name = "Ctrl-C" if signum == signal.SIGINT else "SIGTERM"
    _session, manifest, journal = _ended(subprocess.CompletedProcess([], proc.returncode, out,
                                                                     err), 130)
    assert took < 1.0, f"{took:.2f} s from {name} to exit"
    assert manifest["reason"] == f"interrupted ({name})", manifest["reason"]
    assert [e for e in journal if e["event"] == "loop_abandoned"]


@pytest.mark.parametrize(("hook", "does", "expected"), [
    ("on_tick", "raises", f"{K} raised ValueError in on_tick at hostile_kind.py:"),
    ("start", "garbage", f"{K} returned 42 from start; allowed: a control mode"),
    ("on_event", "garbage", f"{K} returned 42 from on_event; allowed: None or a trigger"),
    ("on_event", "spins", f"{K} stuck in on_event for 0."),
    ("operate", "raises", f"{K} raised ValueError in operate at hostile_kind.py:"),
    ("operate", "spins", f"{K} stuck in operate for 0."),
    ("status", "raises", f"{K} raised ValueError in status at hostile_kind.py:"),
    ("status", "garbage", f"{K} returned 42 from status; allowed: a str"),
    ("status", "spins", f"{K} stuck in status for 0."),
], ids=["on_tick-raises", "start-returns-42", "on_event-returns-42", "on_event-spins",
        "operate-raises", "operate-spins", "status-raises", "status-returns-42",
        "status-spins"])
def test_a_handler_hook_that_raises_returns_garbage_or_hangs_ends_in_one_line(
    hook: str, does: str, expected: str, site: Path, tmp_path: Path
) -> None:
    proc = _dry_run(tmp_path, site, KIND.format(hook=hook, does=does))
    session, manifest, journal = _ended(proc)
    assert manifest["reason"].startswith(expected), manifest["reason"]
    assert expected in proc.stderr.splitlines()[0]
    assert expected in (session / "traceback.txt").read_text()
    if does == "raises":
        failed = next(e for e in journal if e["event"] == "plugin_failed")
        assert failed["error"].startswith(expected) and failed["traceback"] == "traceback.txt"
        assert 'raise ValueError("the kind\'s own bug")' in (session / "traceback.txt").read_text()


def test_a_status_that_raises_on_the_wall_clock_names_the_kind_and_hook_as_on_the_virtual(
    site: Path, tmp_path: Path
) -> None:
    # with --realtime (as on the rig) the panel refreshes: its status is the same bounded call
    proc = _dry_run(tmp_path, site, KIND.format(hook="status", does="raises"), "--realtime")
    session, manifest, _journal = _ended(proc)
    expected = f"{K} raised ValueError in status at hostile_kind.py:"
    assert manifest["reason"].startswith(expected), manifest["reason"]
    assert 'raise ValueError("the kind\'s own bug")' in (session / "traceback.txt").read_text()


def test_a_bug_in_a_built_in_handler_ends_in_one_line_with_the_traceback_in_the_session(
    tmp_path: Path
) -> None:
    # the fault is injected into a built-in kind's handler in the child process only
    script = (
        "import sys\n"
        "from orchestrator.phases.holds import HoldSequence\n"
        "def broken(self, rec):\n"
        "    raise KeyError('level')\n"
        "HoldSequence.on_tick = broken\n"
        "from orchestrator.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n")
    proc = subprocess.run([sys.executable, "-c", script, "dry-run",
                           str(ROOT / "protocols" / "step.yaml"), "--participant", "B01",
                           "--sessions", str(tmp_path / "s"), "--quiet"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, check=False)
    session, manifest, _journal = _ended(proc)
    expected = "phase kind 'step' (from handshake-orchestrator"
    assert manifest["reason"].startswith(expected), manifest["reason"]
    assert "raised KeyError in on_tick at <string>:4 in broken" in manifest["reason"]
    assert "KeyError: 'level'" in (session / "traceback.txt").read_text()
