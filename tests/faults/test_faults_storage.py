"""Session storage faults: a disk that fills mid-trial (a real tmpfs the test mounts) and a
disk that fails after N bytes (``storage.FailingStorage``, like a pulled USB stick). Each
test checks the exit code, the one-line message, the hand's open command on the wire within
the tick of the fault, the manifest's status and reason, and that every file parses."""

from __future__ import annotations

import contextlib
import errno
import io
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from hardware.qb import codec
from hardware.qb.wiretap import read_tap
from orchestrator.recording import storage
from orchestrator.run.launch import report
from tests.faults.harness import (
    FaultAt,
    check_files_parse,
    events,
    manifest,
    resume_completes,
    run_faulty,
)

OPEN_FRAME = codec.set_inputs(0, 0, 1)
MEASURE = codec.get_curr_and_meas(1)
REPO = Path(__file__).resolve().parents[2]


@contextlib.contextmanager
def tmpfs(path: Path, size: str) -> Iterator[Path]:
    """A tmpfs of ``size`` mounted at ``path`` for the test (skipped where it cannot mount)."""
    path.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root): {done.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def fill(folder: Path) -> Path:
    """Take every free byte of ``folder``'s filesystem (another program filling the disk)."""
    filler = folder / "filler.bin"
    with open(filler, "wb", buffering=0) as f:
        for chunk in (65536, 4096, 512, 1):
            try:
                while True:
                    f.write(b"\0" * chunk)
            except OSError as exc:
                assert exc.errno == errno.ENOSPC
    return filler


def open_follows_the_faulty_tick(frames: list[bytes]) -> int:
    """Index of the first open command after a closing reference: the frames just before it
    must be that tick's reference and its measurement (no later tick in between)."""
    for k, frame in enumerate(frames):
        if frame == OPEN_FRAME and k >= 2 and frames[k - 1] == MEASURE:
            ref = frames[k - 2]
            if ref[4] == codec.CMD_SET_INPUTS and ref != OPEN_FRAME:
                return k
    raise AssertionError("no open command right after a tick that held the hand closed")


def one_line_report(outcome) -> list[str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        report(outcome)
    lines = err.getvalue().splitlines()
    assert "Traceback" not in err.getvalue()
    return lines


def test_a_disk_that_fills_mid_trial_opens_the_hand_at_once_and_records_why(tmp_path):
    with tmpfs(tmp_path / "disk", "2M") as disk:
        fault = FaultAt(2, 1.0, lambda rig: rig.extra.update(filler=fill(disk)))
        rig = run_faulty(disk, [fault])
        assert rig.error is None, rig.error
        out = rig.outcome
        assert out.exit_code == 1
        assert out.reason.startswith("session storage failed: [Errno 28] No space left on device")
        lines = one_line_report(out)
        assert lines[0] == f"run aborted: {out.reason}"
        # the open went out in the tick whose write failed, before any later reference
        frames = [e.data for e in rig.hand_plan.tap if e.perf_s >= fault.perf]
        k = open_follows_the_faulty_tick(frames)
        assert all(f[4] != codec.CMD_SET_INPUTS or f != OPEN_FRAME for f in frames[:k])
        m = manifest(rig.session)  # written thanks to the reserve freed at the fault
        assert m["status"] == "aborted" and m["reason"] == out.reason
        assert m["exit_code"] == 1 and m["hand_opened"] is True
        assert events(rig.session, "storage_failed")
        assert not (rig.session / storage.RESERVE_NAME).exists()
        files = check_files_parse(rig.session)
        assert len(files["01-step.csv"]) > 200  # trial 1 complete, trial 2 up to the fault
        assert files["02-step.csv"]
        rig.extra["filler"].unlink()  # the operator frees space; the session goes on
        resume_completes(rig.session, interrupted=2)


def test_storage_pulled_out_mid_trial_says_the_manifest_could_not_be_written(tmp_path):
    # past the start (the manifest with every effective value, the rig profile's copy): mid-trial
    disk = storage.FailingStorage.from_url("fault://disk?after=80000&errno=5")
    storage.inject(disk)
    try:
        rig = run_faulty(tmp_path, [])
    finally:
        storage.inject(None)
    assert rig.error is None, rig.error
    out = rig.outcome
    assert out.exit_code == 1
    assert out.reason.startswith("session storage failed: [Errno 5] Input/output error")
    assert "; the manifest could not be written either ([Errno 5]" in out.reason
    assert one_line_report(out)[0] == f"run aborted: {out.reason}"
    after = [e.data for e in rig.hand_plan.tap if e.perf_s >= disk.failed_perf]
    assert after[0] == OPEN_FRAME  # the first thing on the wire after the failed write
    m = manifest(rig.session)  # the last manifest that could be written
    assert m["status"] == "running" and m["reason"] is None
    files = check_files_parse(rig.session)  # every row accepted before the fault is there
    assert sum(len(rows) for rows in files.values()) > 0


def run_on(disk: storage.FailingStorage, folder: Path):
    """``run_faulty`` (no device faults) with every session file opened on ``disk``."""
    storage.inject(disk)
    try:
        rig = run_faulty(folder, [])
    finally:
        storage.inject(None)
    assert rig.error is None, rig.error
    return rig


def good_run_bytes(folder: Path, only: str) -> int:
    """What a run that fails nothing writes to the ``only`` files: the same on every run (a
    virtual clock, a seeded participant) whose folder path is as long as ``folder``'s."""
    folder.mkdir()
    good = storage.FailingStorage(10**9, only=only)
    assert run_on(good, folder).outcome.exit_code == 0
    return good.written


def fails_at_the_last_write(tmp_path: Path, only: str) -> tuple[storage.FailingStorage, object]:
    """A run whose ``only`` files take every byte but the last: the first failed write is the
    last one to them."""
    disk = storage.FailingStorage(good_run_bytes(tmp_path / "a", only) - 1, only=only)
    (tmp_path / "b").mkdir()
    return disk, run_on(disk, tmp_path / "b")


def trials_all_complete(rig) -> None:
    m = manifest(rig.session)
    every = [t["index"] for t in m["schedule"]["trials"]]
    assert sorted(m["completed_trials"]) == every
    files = check_files_parse(rig.session)
    assert len(files) == len(every) and all(len(rows) > 100 for rows in files.values())


def test_the_manifests_last_update_failing_first_says_every_trial_file_is_complete(tmp_path):
    disk, rig = fails_at_the_last_write(tmp_path, "manifest")
    out = rig.outcome
    assert disk.failures == 1 and disk.first_failed.startswith(".manifest-")
    assert out.exit_code == 1 and out.status == "aborted"
    assert out.reason == (
        f"session storage failed: [Errno 28] No space left on device ({disk.first_failed}) "
        "writing the manifest's last update: every trial file is complete; the manifest keeps "
        "its last good state (status 'running'; `handshake analyze --include-aborted` reads "
        "the session)")
    assert one_line_report(out) == [f"run aborted: {out.reason}",
                                    "every trial was recorded; there is nothing to resume"]
    assert manifest(rig.session)["status"] == "running"
    trials_all_complete(rig)
    assert events(rig.session, "storage_failed")[-1]["error"] == (
        f"[Errno 28] No space left on device ({disk.first_failed})")  # the journal says why


def test_the_journals_last_line_failing_first_is_in_the_manifest(tmp_path):
    disk, rig = fails_at_the_last_write(tmp_path, "journal")
    out = rig.outcome
    assert disk.failures == 1 and disk.first_failed == "journal.jsonl"
    assert out.exit_code == 1 and out.status == "aborted"
    assert out.reason == ("session storage failed: [Errno 28] No space left on device "
                          "(journal.jsonl) after the last trial: every trial file is complete")
    assert one_line_report(out)[:2] == [f"run aborted: {out.reason}",
                                        "every trial was recorded; there is nothing to resume"]
    m = manifest(rig.session)
    assert (m["status"], m["reason"], m["exit_code"]) == ("aborted", out.reason, 1)
    trials_all_complete(rig)


def test_a_journal_that_fills_mid_run_opens_the_hand_and_the_manifest_says_why(tmp_path):
    disk = storage.FailingStorage(good_run_bytes(tmp_path / "a", "journal") // 2, only="journal")
    (tmp_path / "b").mkdir()
    rig = run_on(disk, tmp_path / "b")
    out = rig.outcome
    assert out.exit_code == 1
    assert out.reason.startswith("session storage failed: [Errno 28] No space left on device "
                                 "(journal.jsonl)")
    assert not out.every_trial_done
    assert one_line_report(out)[1].startswith("every file recorded so far is kept; continue "
                                              "with: handshake resume ")
    after = [e.data for e in rig.hand_plan.tap if e.perf_s >= disk.failed_perf]
    assert OPEN_FRAME in after[:3]  # opened within the tick of the failed write
    m = manifest(rig.session)  # the manifest is not on the failing files: it says it all
    assert (m["status"], m["reason"], m["hand_opened"]) == ("aborted", out.reason, True)
    check_files_parse(rig.session)
    resume_completes(rig.session, interrupted=max(m["completed_trials"], default=0) + 1)


def test_a_fault_disk_url_names_the_files_it_fails():
    disk = storage.FailingStorage.from_url("fault://disk?after=5&errno=5&only=manifest")
    assert (disk.after, disk.errno, disk.only) == (5, 5, "manifest")
    assert disk.covers("/s/.manifest-x1.tmp") and disk.covers("manifest.json")
    assert not disk.covers("/s/journal.jsonl") and not disk.covers("/s/01-step.csv")
    with pytest.raises(ValueError, match="only='disk': choose one of manifest, journal, "
                                         "trials, responses"):
        storage.FailingStorage.from_url("fault://disk?after=5&only=disk")


def test_a_full_disk_under_the_command_line_exits_1_with_one_line_and_no_traceback(tmp_path):
    protocol = REPO / "protocols" / "step.yaml"
    tap = tmp_path / "hand.tap"
    code = (
        "import sys\n"
        "from orchestrator.recording import storage\n"
        "storage.inject(storage.FailingStorage.from_url('fault://disk?after=120000'))\n"
        "from orchestrator.cli import main\n"
        f"sys.exit(main(['dry-run', {str(protocol)!r}, '--quiet', '--sessions', "
        f"{str(tmp_path / 's')!r}, '--wiretap', {str(tap)!r}]))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr
    first = done.stderr.splitlines()[0]
    assert first.startswith("run aborted: session storage failed: [Errno 28] No space left "
                            "on device (")
    assert first.endswith("; the manifest could not be written either ([Errno 28] No space "
                          "left on device (" + first.rsplit("(", 1)[1])
    frames = [f for _, f in read_tap(tap)]
    k = open_follows_the_faulty_tick(frames)
    assert frames[k] == OPEN_FRAME
    folder = Path(done.stdout.strip().splitlines()[-1])
    m = json.loads((folder / "manifest.json").read_text())
    assert m["status"] == "running"  # as it was last written; the message says so
    check_files_parse(folder)


def refused_for_space(code: int, err: str, sessions: Path, tap: Path | None,
                      way_out: str = "or choose another --sessions folder") -> None:
    """Exit 2, the free-space line last (after the doctor's lines on the real rig), and no
    port opened (no frame on the hand's wiretap)."""
    assert code == 2, err
    assert "Traceback" not in err
    line = err.strip().splitlines()[-1]
    assert line.startswith(f"not started: {sessions}: only "), err
    assert line.endswith(f"(twice the estimate) {way_out}"), line
    assert tap is None or not tap.exists()  # the (emulated) hand was never opened


def test_too_little_free_space_is_refused_with_exit_2_before_any_port_opens(tmp_path):
    with tmpfs(tmp_path / "disk", "512k") as disk:
        tap = tmp_path / "hand.tap"
        done = subprocess.run(
            [sys.executable, "-m", "orchestrator", "dry-run", str(REPO / "protocols/step.yaml"),
             "--sessions", str(disk / "s"), "--wiretap", str(tap)],
            capture_output=True, text=True, timeout=60, cwd=REPO,
            env={**os.environ, "PYTHONPATH": str(REPO)})
        refused_for_space(done.returncode, done.stderr, disk / "s", tap)
        assert done.stderr.splitlines() == [done.stderr.strip()]
        assert not (disk / "s").exists()  # and no session folder was made


@pytest.mark.parametrize("under", [False, True])
def test_sessions_at_a_regular_file_is_refused_with_exit_2_before_anything_opens(tmp_path,
                                                                                 under):
    afile = tmp_path / "passwd"
    afile.write_text("root:x:0:0\n")
    tap = tmp_path / "hand.tap"
    done = subprocess.run(
        [sys.executable, "-m", "orchestrator", "dry-run", str(REPO / "protocols/step.yaml"),
         "--participant", "P01", "--sessions", str(afile / "s" if under else afile),
         "--wiretap", str(tap)],
        capture_output=True, text=True, timeout=60, cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)})
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [done.stderr.strip()]
    assert f"{afile} is a file, not a folder" in done.stderr and "--sessions" in done.stderr
    assert not tap.exists()  # the emulated hand was never opened
    assert afile.read_text() == "root:x:0:0\n"


def rig_ports(tap: Path) -> list[str]:
    """``--hand``/``--sensors`` for a run on the emulated devices (the hand's frames tapped):
    the real-rig path, whose doctor --force lets past so the run's own check refuses."""
    return ["--hand", f"qbsim://?wiretap={tap}", "--sensors", "fsrsim://", "--force"]


def test_run_refuses_too_little_free_space_before_any_port_opens(tmp_path, capsys):
    from orchestrator.cli import main as handshake

    with tmpfs(tmp_path / "disk", "512k") as disk:
        tap = tmp_path / "hand.tap"
        code = handshake(["run", str(REPO / "protocols/step.yaml"), "--participant", "P01",
                          "--sessions", str(disk / "s"), *rig_ports(tap)])
        refused_for_space(code, capsys.readouterr().err, disk / "s", tap)
        assert not (disk / "s").exists()


def test_resume_refuses_too_little_free_space_and_leaves_the_session_as_it_was(tmp_path,
                                                                              capsys):
    import shutil

    from orchestrator.cli import main as handshake
    from orchestrator.control.clock import VirtualClock
    from orchestrator.run.launch import prepare_new
    from tests.study_helpers import tree

    prepared = prepare_new(REPO / "protocols/step.yaml", "P01", tmp_path / "s", VirtualClock(),
                           mode="dry-run")  # a session that stopped before its first trial
    prepared.session.close()
    with tmpfs(tmp_path / "disk", "512k") as disk:
        session = Path(shutil.copytree(prepared.session.path, disk / "session"))
        before = tree(session)
        code = handshake(["resume", str(session), "--quiet"])
        refused_for_space(code, capsys.readouterr().err, session, None,
                          "there (a session resumes in its own folder)")
        assert tree(session) == before  # nothing written: no resume recorded, no journal line


def test_study_next_refuses_too_little_free_space_before_any_port_opens(tmp_path, capsys):
    from orchestrator.cli import main as handshake
    from tests.study_helpers import make_study, tree

    with tmpfs(tmp_path / "disk", "512k") as disk:
        folder, _ = make_study(disk, 2)
        before = tree(folder)
        tap = tmp_path / "hand.tap"
        capsys.readouterr()
        code = handshake(["study", "next", str(folder), *rig_ports(tap)])
        refused_for_space(code, capsys.readouterr().err, folder / "sessions", tap,
                          "there (a study's sessions stay in its folder)")
        assert tree(folder) == before  # no session folder, nothing in the study's journal


def test_the_estimate_bounds_what_a_shipped_protocol_writes(tmp_path):
    from orchestrator.protocol.schedule import build_schedule
    from orchestrator.run.launch import load_checked_protocol

    protocol = load_checked_protocol(REPO / "protocols/step.yaml")
    trials = build_schedule(protocol, "sim01").trials
    done = subprocess.run([sys.executable, "-m", "orchestrator", "dry-run",
                           str(REPO / "protocols/step.yaml"), "--quiet",
                           "--sessions", str(tmp_path / "s")],
                          capture_output=True, text=True, timeout=60, cwd=REPO,
                          env={**os.environ, "PYTHONPATH": str(REPO)})
    assert done.returncode == 0, done.stderr
    folder = Path(done.stdout.strip().splitlines()[-1])
    written = sum(p.stat().st_size for p in folder.iterdir())
    estimate = storage.estimate_session_bytes(protocol, trials)
    assert written < estimate < 10 * written + storage.MARGIN_BYTES
    assert storage.space_problem(tmp_path, protocol, trials) is None
