"""Without the permission, ``--rt`` stops the run with exit code 2 before any port opens, saying
how to grant it; ``--rt-optional`` runs anyway and records the refusal in the manifest.

The permission is taken away in a child process: RLIMIT_RTPRIO and RLIMIT_MEMLOCK lowered
(always allowed), and, when the tests run as root, CAP_SYS_NICE and CAP_IPC_LOCK dropped from
the child's capability sets with ``setpriv``."""

from __future__ import annotations

import json
import os
import pty
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CAPS = "-sys_nice,-ipc_lock"


def _unprivileged(cmd: list[str]) -> tuple[list[str], object]:
    """``cmd`` without real-time permission: (argv, preexec_fn)."""

    def lower_limits() -> None:
        resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
        resource.setrlimit(resource.RLIMIT_MEMLOCK, (64 << 10, 64 << 10))

    if os.geteuid() == 0:
        setpriv = shutil.which("setpriv")
        if setpriv is None:
            pytest.skip("running as root and setpriv (util-linux) is missing: cannot take "
                        "CAP_SYS_NICE away from a child")
        cmd = [setpriv, f"--inh-caps={CAPS}", f"--bounding-set={CAPS}", "--", *cmd]
    return cmd, lower_limits


def handshake(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    argv, pre = _unprivileged([sys.executable, "-m", "orchestrator", *args])
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(argv, preexec_fn=pre, env=env, cwd=cwd, capture_output=True,
                          text=True, timeout=120)


def test_refused_rt_on_dry_run_is_exit_2_with_how_to_grant_and_no_session(tmp_path):
    proc = handshake("dry-run", str(ROOT / "protocols/step.yaml"), "--rt", "80",
                     "--sessions", str(tmp_path / "s"), cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "SCHED_FIFO 80 refused" in proc.stderr
    assert "limits.d" in proc.stderr and "rtprio 95" in proc.stderr
    assert "setcap cap_sys_nice+ep" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "s").exists()  # no session folder, so nothing was connected


def test_refused_rt_on_run_never_opens_the_hands_port(tmp_path):
    master, slave = pty.openpty()
    hand_port = os.ttyname(slave)
    try:
        proc = handshake("run", str(ROOT / "protocols/step.yaml"), "--participant", "p01",
                         "--hand", hand_port, "--sensors", hand_port, "--rt", "80",
                         "--sessions", str(tmp_path / "s"), cwd=tmp_path)
        os.set_blocking(master, False)
        try:
            sent = os.read(master, 4096)
        except BlockingIOError:
            sent = b""
    finally:
        os.close(master)
        os.close(slave)
    assert proc.returncode == 2, proc.stderr
    assert "no port was opened" in proc.stderr and "SCHED_FIFO 80 refused" in proc.stderr
    assert sent == b""  # not one byte reached the hand: it was never activated
    assert not (tmp_path / "s").exists()


def test_refused_memory_lock_names_the_memlock_line(tmp_path):
    proc = handshake("dry-run", str(ROOT / "protocols/step.yaml"), "--lock-memory",
                     "--sessions", str(tmp_path / "s"), cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "mlockall refused" in proc.stderr and "memlock unlimited" in proc.stderr
    assert "cap_ipc_lock" in proc.stderr


def test_rt_optional_runs_and_records_the_refusal(tmp_path):
    proc = handshake("dry-run", str(ROOT / "protocols/step.yaml"), "--rt", "80",
                     "--rt-optional", "--quiet", "--sessions", str(tmp_path / "s"),
                     cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "warning:" in proc.stderr and "--rt-optional" in proc.stderr
    session = Path(proc.stdout.strip().splitlines()[-1])
    m = json.loads((session / "manifest.json").read_text())
    assert m["status"] == "completed"
    rt = m["realtime"]
    assert rt["optional"] is True
    assert any("SCHED_FIFO 80 refused" in w for w in rt["warnings"])
    # what was actually granted: the loop stayed at normal priority
    assert rt["granted"]["threads"]["loop"]["policy"] == "SCHED_OTHER"
    events = [json.loads(x)["event"] for x in (session / "journal.jsonl").read_text().split("\n")
              if x]
    assert "realtime_refused" in events


def test_resume_takes_rt_and_a_refusal_leaves_the_session_untouched(tmp_path):
    from orchestrator.cli import main

    assert main(["dry-run", str(ROOT / "protocols/step.yaml"), "--participant", "rs01",
                 "--sessions", str(tmp_path), "--quiet"]) == 0
    session = next(tmp_path.glob("rs01/*step"))
    mpath = session / "manifest.json"
    m = json.loads(mpath.read_text())
    m.update(completed_trials=[1, 2], status="aborted", reason="test: cut short")
    mpath.write_text(json.dumps(m))
    before = mpath.read_bytes()
    proc = handshake("resume", str(session), "--dry-run", "--rt", "80", "--quiet", cwd=tmp_path)
    assert proc.returncode == 2 and "SCHED_FIFO 80 refused" in proc.stderr
    assert mpath.read_bytes() == before  # refused before prepare_resume touched anything
    from tests.realtime_drive import skip_without_fifo

    skip_without_fifo()
    assert main(["resume", str(session), "--dry-run", "--rt", "80", "--quiet"]) == 0
    m = json.loads(mpath.read_text())
    assert m["status"] == "completed"
    assert m["realtime"]["granted"]["threads"]["loop"]["policy"] == "SCHED_FIFO"
    assert m["resumes"][-1]["provenance"]["python"]["version"]


def test_study_next_dry_run_takes_rt_as_dry_run_does(tmp_path):
    from orchestrator.cli import main
    from tests.study_helpers import make_study

    folder, _ = make_study(tmp_path, 1)
    proc = handshake("study", "next", str(folder), "--dry-run", "--rt", "80", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "SCHED_FIFO 80 refused" in proc.stderr and "Traceback" not in proc.stderr
    assert not list((folder / "sessions").glob("*/*"))  # refused before any session folder
    assert "session_started" not in (folder / "journal.jsonl").read_text()
    proc = handshake("study", "next", str(folder), "--dry-run", "--rt", "80", "--rt-optional",
                     cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    session = Path(proc.stdout.strip().splitlines()[-1])
    rt = json.loads((session / "manifest.json").read_text())["realtime"]
    assert rt["requested"]["priority"] == 80 and rt["optional"] is True
    assert any("SCHED_FIFO 80 refused" in w for w in rt["warnings"])
    assert rt["granted"]["threads"]["loop"]["policy"] == "SCHED_OTHER"
    assert main(["study", "status", str(folder)]) == 0


def test_study_next_dry_run_with_rt_runs_the_loop_sched_fifo(tmp_path, capsys):
    from orchestrator.cli import main
    from tests.realtime_drive import skip_without_fifo
    from tests.study_helpers import make_study

    skip_without_fifo()
    folder, _ = make_study(tmp_path, 1)
    capsys.readouterr()
    assert main(["study", "next", str(folder), "--dry-run", "--rt", "80"]) == 0
    session = Path(capsys.readouterr().out.strip().splitlines()[-1])
    rt = json.loads((session / "manifest.json").read_text())["realtime"]
    assert rt["requested"]["priority"] == 80
    assert rt["granted"]["threads"]["loop"]["policy"] == "SCHED_FIFO"
