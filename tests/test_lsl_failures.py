"""LSL failing never stops a run: an outlet whose push raises or that cannot open is reported
once (journal, panel) and the run completes; without the extra, --lsl exits 2 naming the
pip install before anything is opened."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.control.clock import VirtualClock
from orchestrator.lab.lsl import LabStreams
from orchestrator.lab.options import LabOptions, lab_streams
from orchestrator.operator.snapshot import Snapshot, SnapshotBox
from orchestrator.run.launch import prepare_new
from orchestrator.simulation.rig import SimRunOptions, build_sim_rig, run_prepared
from tests.lsl_support import lsl_environment, pylsl_or_skip, short_protocol

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def pylsl(tmp_path: Path):
    os.environ.setdefault("LSLAPICFG", lsl_environment(tmp_path)["LSLAPICFG"])
    return pylsl_or_skip()


class _FailingOutlets:
    """An outlet factory (it runs in the publisher process, so it is picklable): the
    ``kind`` outlet cannot open (``after`` < 0) or its pushes raise after ``after`` chunks."""

    def __init__(self, kind: str, after: int) -> None:
        self.kind = kind
        self.after = after

    def __call__(self, info):
        import pylsl

        after = self.after

        class PushFails(pylsl.StreamOutlet):
            calls = 0

            def push_chunk(self, *a, **k):
                PushFails.calls += 1
                if PushFails.calls > after:
                    raise OSError("network is unreachable")
                return super().push_chunk(*a, **k)

        if info.name().endswith(f"-{self.kind}"):
            if after < 0:
                raise RuntimeError("could not create outlet")
            return PushFails(info)
        return pylsl.StreamOutlet(info)


def _failing_factory(pylsl, kind: str, after: int):
    return _FailingOutlets(kind, after)


def _run(tmp_path: Path, factory) -> tuple[object, Path]:
    protocol, _prefix = short_protocol(tmp_path)
    clock = VirtualClock()
    args = SimRunOptions(quiet=True, sessions=tmp_path / "s")
    lab_options = LabOptions(lsl=True, wait_s=0.0)
    prepared = prepare_new(protocol, "sim01", tmp_path / "s", clock, mode="dry-run")
    rig = build_sim_rig(prepared, clock)
    with lab_streams(lab_options, prepared, clock, "dry-run", outlet_factory=factory) as lab:
        outcome = run_prepared(prepared, rig, clock, args, lab=lab)
    return outcome, prepared.session.path


def _journal(session: Path) -> list[dict]:
    return [json.loads(x) for x in (session / "journal.jsonl").read_text().splitlines()]


def _rows(session: Path) -> int:
    return sum(len(f.read_text().splitlines()) - 1 for f in session.glob("[0-9][0-9]-*.csv"))


# the first push raises: how many chunks the publisher pushes in a short dry run depends on
# the wall time it takes (it drains every 50 ms), so a later failure might never come
@pytest.mark.parametrize("after", [0, -1], ids=["push_raises", "outlet_cannot_open"])
def test_a_failing_outlet_is_reported_once_and_the_run_completes(tmp_path, pylsl, after):
    outcome, session = _run(tmp_path, _failing_factory(pylsl, "hand", after))
    assert outcome.exit_code == 0 and outcome.status == "completed"
    journal = _journal(session)
    failed = [e for e in journal if e["event"] == "lsl_failed"]
    assert len(failed) == 1 and failed[0]["stream"].endswith("-hand")
    assert "the run goes on" in failed[0]["effect"]
    closed = next(e for e in journal if e["event"] == "lsl_closed")
    assert closed["sensors_samples"] == _rows(session) > 0  # the other streams went on
    assert closed["markers"] > 0
    assert len(closed["failures"]) == (1 if after >= 0 else 0)


def test_the_panel_shows_the_failure(tmp_path, pylsl):
    protocol, _prefix = short_protocol(tmp_path)
    clock = VirtualClock()
    prepared = prepare_new(protocol, "sim01", tmp_path / "s", clock, mode="dry-run")
    streams = LabStreams(pylsl, prepared.session, prepared.protocol, clock,
                         outlet_factory=_failing_factory(pylsl, "hand", 0))
    streams.open()
    streams.ticks.offer((0.0, True, 1.0, 2.0, 3.0, 6.0, 100, 90, 40))
    box = SnapshotBox()

    class Orch:  # what attach() reads of the orchestrator: its loop, writer and box
        loop = argparse.Namespace(on_tick=lambda rec: None)
        writer = None

    orch = Orch()
    orch.box = box
    with streams.attach(orch):
        for _ in range(200):
            if streams.warnings:
                break
            streams._stop.wait(0.01)
        orch.box.value = Snapshot(warnings=("F_h near its limit",))
    streams.close()
    assert box.value.warnings[0] == "F_h near its limit"
    assert any("-hand stopped: OSError: network is unreachable" in w
               for w in box.value.warnings)


def _cli_without_pylsl(tmp_path: Path, *argv: str) -> subprocess.CompletedProcess:
    code = ("import sys; sys.modules['pylsl'] = None\n"
            "from orchestrator.cli import main\n"
            f"sys.exit(main({list(argv)!r}))")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=60)


def test_lsl_without_the_extra_exits_2_naming_the_install(tmp_path: Path) -> None:
    protocol, _ = short_protocol(tmp_path)
    done = _cli_without_pylsl(tmp_path, "dry-run", str(protocol), "--sessions",
                              str(tmp_path / "s"), "--lsl")
    assert done.returncode == 2
    assert "pip install 'handshake-orchestrator[lsl]'" in done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "s").exists()  # nothing was made, no port was opened


def test_a_protocol_asking_for_lsl_without_the_extra_exits_2(tmp_path: Path) -> None:
    protocol, _ = short_protocol(tmp_path, extra="  enabled: true\n")
    done = _cli_without_pylsl(tmp_path, "dry-run", str(protocol), "--sessions",
                              str(tmp_path / "s"))
    assert done.returncode == 2 and "pip install" in done.stderr
    (session,) = (tmp_path / "s").glob("*/*")
    manifest = json.loads((session / "manifest.json").read_text())
    assert manifest["status"] == "aborted" and "pip install" in manifest["reason"]
    assert "hardware" not in manifest or not manifest["hardware"]  # no device was connected
