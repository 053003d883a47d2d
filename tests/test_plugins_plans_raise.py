"""A kind's ``plans`` is plug-in code that runs before any session exists (when the schedule
is frozen): when it raises, every command that freezes a schedule ends with one line naming
the package and the phase, exit 2, no traceback and no session folder."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.plugin_dists import ROOT, handshake, make_dist

SOURCE = (ROOT / "tests" / "data" / "plugins" / "grip_hold.py").read_text()
RAISING = SOURCE.replace("        return [api.PlanDraft(levels=(spec.level,)",
                         "        raise RuntimeError('no plans today')\n"
                         "        return [api.PlanDraft(levels=(spec.level,)")


@pytest.mark.parametrize("command", ["schedule", "dry-run"])
def test_a_plans_that_raises_is_one_line_naming_the_package(command: str, tmp_path: Path) -> None:
    assert RAISING != SOURCE
    site = make_dist(tmp_path / "site", "grip-lab",
                     {"handshake.phases": {"grip_hold": "grip_hold:KIND"}},
                     {"grip_hold.py": RAISING})
    protocol = tmp_path / "grip.yaml"
    protocol.write_text("name: grip\nphases:\n  - {kind: grip_hold, name: hold}\n")
    where = ["--sessions", str(tmp_path / "sessions")] if command == "dry-run" else []
    proc = handshake([command, str(protocol), "--participant", "G01", *where], pythonpath=site)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "plug-in package 'grip-lab'" in lines[0], lines[0]
    assert "plans() of phase 'hold' failed (RuntimeError: no plans today)" in lines[0], lines[0]
    assert not (tmp_path / "sessions").exists()


SPINNING = SOURCE.replace("        return [api.PlanDraft(levels=(spec.level,)",
                          "        import os, pathlib\n"
                          "        pathlib.Path(os.environ['GRIP_MARK']).write_text('spinning')\n"
                          "        while True:\n"
                          "            pass\n"
                          "        return [api.PlanDraft(levels=(spec.level,)")


@pytest.mark.parametrize(("signum", "name"), [(signal.SIGINT, "Ctrl-C"),
                                            (signal.SIGTERM, "SIGTERM")], ids=["SIGINT", "SIGTERM"])
def test_ctrl_c_or_sigterm_while_plug_in_code_plans_is_one_line_and_exit_130(
    signum: int, name: str, tmp_path: Path
) -> None:
    assert SPINNING != SOURCE
    site = make_dist(tmp_path / "site", "grip-lab",
                     {"handshake.phases": {"grip_hold": "grip_hold:KIND"}},
                     {"grip_hold.py": SPINNING})
    protocol = tmp_path / "grip.yaml"
    protocol.write_text("name: grip\nphases:\n  - {kind: grip_hold, name: hold}\n")
    mark = tmp_path / "mark"
    env = dict(os.environ, GRIP_MARK=str(mark),
               PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "schedule", str(protocol),
                             "--participant", "G01"], cwd=ROOT, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not mark.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert mark.exists(), proc.communicate(timeout=5)
    proc.send_signal(signum)
    _out, err = proc.communicate(timeout=10)
    assert proc.returncode == 130, err  # not 143, death by SIGTERM, as the README's table says
    assert "Traceback" not in err and err.strip() == f"handshake schedule: interrupted ({name})"


def test_a_worker_forked_under_the_commands_sigterm_handling_dies_of_sigterm_as_usual() -> None:
    # a pool's worker (fork) inherits the parent's handler: it must not raise there
    script = (
        "import multiprocessing as mp, os, signal, time\n"
        "from orchestrator.operator.signals import sigterm_as_interrupt\n"
        "with sigterm_as_interrupt():\n"
        "    child = mp.get_context('fork').Process(target=time.sleep, args=(30,))\n"
        "    child.start()\n"
        "    time.sleep(0.2)\n"
        "    child.terminate()\n"
        "    child.join(10)\n"
        "    print(child.exitcode)\n")
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                          text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(-signal.SIGTERM) and "Traceback" not in proc.stderr
