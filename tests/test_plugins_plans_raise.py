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


def test_ctrl_c_while_plug_in_code_plans_is_one_line_and_exit_130(tmp_path: Path) -> None:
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
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=10)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip() == "handshake schedule: interrupted (Ctrl-C)"
