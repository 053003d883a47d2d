"""Cutting streams by trial from the session's markers (orchestrator.lab.xdf_trials), on
streams built here as pyxdf returns them: redone trials, handshakes, a crash inside a trial."""

from __future__ import annotations

import json

import numpy as np

from orchestrator.lab.xdf_trials import attempts, cut, handshake_of, kept, streams_of


def _markers(events: list[tuple[float, dict]]) -> dict:
    return {"info": {"name": ["hs-markers"], "source_id": ["handshake:P1/S:markers"],
                     "channel_count": ["1"]},
            "time_stamps": np.array([ts for ts, _ in events]),
            "time_series": [[json.dumps(m)] for _, m in events]}


def _emg(t0: float, t1: float, hz: float) -> dict:
    stamps = t0 + np.arange(int((t1 - t0) * hz)) / hz  # 64 Hz: exact in binary
    return {"info": {"name": ["EMG"], "source_id": ["amp-1"], "channel_count": ["2"],
                     "desc": [{"channels": [{"channel": [{"label": ["flexor"]},
                                                         {"label": ["extensor"]}]}]}]},
            "time_stamps": stamps,
            "time_series": np.column_stack([stamps, -stamps]).astype(np.float32)}


EVENTS = [
    (100.0, {"event": "lsl_started", "lsl_offset_s": 90.0}),
    (101.0, {"event": "trial_started", "trial": 1, "controller": "impedance", "phase": "p"}),
    (101.5, {"event": "handshake_started", "n": 1}),
    (102.5, {"event": "handshake_ended", "n": 1}),
    (103.0, {"event": "trial_ended", "trial": 1, "completed": True}),
    (104.0, {"event": "trial_started", "trial": 2, "controller": "pi", "phase": "p"}),
    (105.0, {"event": "emergency_stop", "reason": "x"}),
    (105.1, {"event": "trial_ended", "trial": 2, "completed": False}),
    (105.2, {"event": "run_ended", "status": "aborted"}),
    (200.0, {"event": "lsl_started", "lsl_offset_s": 195.0}),
    (201.0, {"event": "trial_started", "trial": 2, "controller": "pi", "phase": "p"}),
    (203.0, {"event": "trial_ended", "trial": 2, "completed": True}),
    (204.0, {"event": "trial_started", "trial": 3, "controller": "pi", "phase": "p"}),
    (204.5, {"event": "run_ended", "status": "failed"}),
]


def test_the_aborted_attempt_of_a_redone_trial_is_skipped() -> None:
    markers, _emg_stream = streams_of([_markers(EVENTS), _emg(100, 210, 64)])
    every = attempts(markers)
    assert [(a.trial, a.completed) for a in every] == [(1, True), (2, False), (2, True),
                                                       (3, False)]
    chosen = kept(every)
    assert [(a.trial, a.start, a.end) for a in chosen] == [(1, 101.0, 103.0),
                                                          (2, 201.0, 203.0),
                                                          (3, 204.0, 204.5)]
    assert chosen[1].lsl_offset_s == 195.0  # the resumed part's clock
    assert chosen[2].completed is False  # cut short and never redone: kept, marked so


def test_samples_inside_a_trial_and_its_handshakes_are_cut_with_their_labels() -> None:
    markers, emg = streams_of([_markers(EVENTS), _emg(100, 210, 64)])
    assert emg.labels == ["flexor", "extensor"] and emg.numeric
    first = kept(attempts(markers))[0]
    idx, samples = cut(emg, first)
    assert emg.stamps[idx[0]] == 101.0 and emg.stamps[idx[-1]] == 103.0  # ends included
    assert len(samples) == len(idx) == 129  # 2 s at 64 Hz, both ends
    assert samples[0].tolist() == [101.0, -101.0]
    shakes = handshake_of(emg.stamps[idx], first)
    inside = [ts for ts, n in zip(emg.stamps[idx], shakes, strict=True) if n == 1]
    assert min(inside) >= 101.5 and max(inside) <= 102.5 and len(inside) == 65
    assert set(shakes) == {None, 1}


def _cli(*argv: str, block_pyxdf: bool = False):
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    code = ("import sys\n" + ("sys.modules['pyxdf'] = None\n" if block_pyxdf else "") +
            f"from orchestrator.cli import main\nsys.exit(main({list(argv)!r}))")
    return subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=str(root)),
                          capture_output=True, text=True, timeout=60)


def test_xdf_without_pyxdf_or_with_a_bad_file_says_so_in_one_line(tmp_path) -> None:
    session = tmp_path / "P1" / "S"
    session.mkdir(parents=True)
    (session / "manifest.json").write_text("{}")
    bad = tmp_path / "rec.xdf"
    bad.write_bytes(b"not an xdf file")
    missing = _cli("xdf", str(bad), str(session), block_pyxdf=True)
    assert missing.returncode == 2
    assert missing.stderr.strip() == ("reading XDF needs the xdf extra; install it with: pip "
                                      "install 'handshake-orchestrator[xdf]'  (in a checkout: "
                                      "pip install pyxdf)")
    damaged = _cli("xdf", str(bad), str(session))
    assert damaged.returncode == 2 and "Traceback" not in damaged.stderr
    assert damaged.stderr.startswith(f"{bad}: not a readable XDF file")
    assert len(damaged.stderr.strip().splitlines()) == 1
    nosession = _cli("xdf", str(bad), str(tmp_path / "P1" / "nope"))
    assert nosession.returncode == 2
    assert nosession.stderr.strip() == (f"{tmp_path / 'P1' / 'nope'}: no such session folder; "
                                        "give the folder a run or dry run printed on its last "
                                        "line (sessions/<participant>/<time>-<protocol>)")


def test_xdf_bad_input_is_one_line_saying_how_to_fix_and_no_pyxdf_traceback(tmp_path) -> None:
    session = tmp_path / "P1" / "S"
    session.mkdir(parents=True)
    (session / "manifest.json").write_text("{}")
    chunked = tmp_path / "chunked.xdf"  # the magic, then a chunk length pyxdf cannot read
    chunked.write_bytes(b"XDF:" + b"\xff" * 64)
    cases = {tmp_path / "nope.xdf": "no such file", tmp_path: "a folder, not an XDF file",
             chunked: "not a readable XDF file (no stream in it; pyxdf: Error reading chunk"}
    for path, what in cases.items():
        done = _cli("xdf", str(path), str(session))
        assert done.returncode == 2, done.stderr
        assert "Traceback" not in done.stderr and len(done.stderr.splitlines()) == 1, done.stderr
        assert done.stderr.startswith(f"{path}: {what}")
        assert done.stderr.rstrip().endswith("give the .xdf file LabRecorder wrote)")
    for path in (tmp_path, chunked):  # a folder, but not a session's; a file
        other = _cli("xdf", str(chunked), str(path))
        assert other.returncode == 2
        assert other.stderr.startswith(f"{path}: not a session folder (no manifest.json); give")


def _sensors(t0: float, t1: float) -> dict:
    stamps = t0 + np.arange(int((t1 - t0) * 64)) / 64
    f_h = np.where((stamps >= 101.5) & (stamps <= 102.5), 20.0, 0.0)
    labels = [{"label": [x]} for x in ("FSR1", "FSR2", "FSR3", "F_h")]
    return {"info": {"name": ["hs-sensors"], "source_id": ["handshake:P1/S:sensors"],
                     "channel_count": ["4"], "desc": [{"channels": [{"channel": labels}]}]},
            "time_stamps": stamps,
            "time_series": np.column_stack([f_h, f_h, f_h, f_h]).astype(np.float32)}


def test_segments_carry_the_trial_its_controller_completion_and_handshakes(tmp_path) -> None:
    import csv

    from orchestrator.lab.xdf_files import write_session
    from orchestrator.lab.xdf_plot import plot_trial

    mocap = {"info": {"name": ["mocap triggers"], "source_id": ["vicon-1"],
                      "channel_count": ["1"]},
             "time_stamps": np.array([101.2, 102.0, 150.0, 202.0]),
             "time_series": [["a"], ["b"], ["between"], ["c"]]}
    streams = streams_of([_markers(EVENTS), _sensors(100, 210), _emg(100, 210, 64), mocap])
    session = tmp_path / "P1" / "S"
    written = write_session(streams, session, tmp_path / "out", plot_trial)
    assert (written.trials, written.skipped) == (3, 1)
    names = sorted(p.name for p in written.files)
    assert "trial-001_mocap_triggers.csv" in names and "trial-002.png" in names
    with (tmp_path / "out" / "trial-001_EMG.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["trial", "controller", "completed", "handshake", "lsl_time",
                             "session_t", "flexor", "extensor"]
    assert {(r["trial"], r["controller"], r["completed"]) for r in rows} == {
        ("1", "impedance", "True")}
    assert float(rows[0]["session_t"]) == 101.0 - 90.0  # minus the part's lsl_offset_s
    assert {r["handshake"] for r in rows} == {"", "1"}
    with (tmp_path / "out" / "trial-002_mocap_triggers.csv").open() as f:
        marks = list(csv.DictReader(f))
    assert [(m["ch1"], m["session_t"]) for m in marks] == [("c", "7.000000")]  # 202 - 195
    with (tmp_path / "out" / "segments.csv").open() as f:
        index = list(csv.DictReader(f))
    assert [(r["trial"], r["completed"]) for r in index if r["stream"] == "EMG"] == [
        ("1", "True"), ("2", "True"), ("3", "False")]
    assert (tmp_path / "out" / "trial-001.png").stat().st_size > 10_000
