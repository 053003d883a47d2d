"""Session folder: refuses to overwrite, trial CSV format and flushing, journal, manifest."""

from __future__ import annotations

import csv
import json
import re
from datetime import UTC, datetime

import pytest

from hardware.base import SensorSample
from orchestrator.control.clock import VirtualClock
from orchestrator.control.loop import TickRecord
from orchestrator.control.modes import TickInputs
from orchestrator.core.ids import is_participant_id
from orchestrator.recording.session import CLOCK_COLUMNS, TRIAL_COLUMNS, Session

WHEN = datetime(2026, 3, 4, 5, 6, 7, tzinfo=UTC)


@pytest.fixture
def protocol(tmp_path):
    p = tmp_path / "study.yaml"
    p.write_bytes(b"name: user_study\n# bytes kept exactly\r\n")
    return p


def _make(tmp_path, protocol, clock=None, participant="P01"):
    return Session.create(tmp_path / "sessions", participant, "user_study", protocol,
                          clock=clock or VirtualClock(), utc=WHEN, utc_source=lambda: WHEN)


def _record(t, q_ref=1234, F_r=17.4, sample=True):
    s = SensorSample((500, 400, 3), 42, 1000, t) if sample else None
    inp = TickInputs(t, s, (1.5, 2.25, 0.0), 3.75, 3.0, True, 900, 120)
    return TickRecord(inp, q_ref, F_r, None, 0.0)


def test_create_lays_out_the_folder_and_copies_the_protocol(tmp_path, protocol):
    s = _make(tmp_path, protocol)
    assert s.path == tmp_path / "sessions" / "P01" / "20260304T050607Z-user_study"
    assert (s.path / "protocol.yaml").read_bytes() == protocol.read_bytes()
    m = json.loads((s.path / "manifest.json").read_text())
    assert m["status"] == "running" and m["participant"] == "P01"
    assert m["started_utc"] == "2026-03-04T05:06:07.000Z" and len(m["protocol_sha256"]) == 64
    s.close()


def test_refuses_an_existing_folder_and_bad_participant_ids(tmp_path, protocol):
    _make(tmp_path, protocol).close()
    with pytest.raises(ValueError, match="already exists"):
        _make(tmp_path, protocol)
    for bad in ("", "../x", "a b", "P/1", "-lead", "_x", "P01\n", "x" * 33):
        with pytest.raises(ValueError, match=re.escape(repr(bad))):
            _make(tmp_path, protocol, participant=bad)
        assert not is_participant_id(bad)


def test_manifest_update_replaces_atomically_without_leftovers(tmp_path, protocol):
    s = _make(tmp_path, protocol)
    s.update_manifest(q0=9000, status="completed")
    assert json.loads((s.path / "manifest.json").read_text())["q0"] == 9000
    assert sorted(p.name for p in s.path.iterdir()) == ["journal.jsonl", "manifest.json",
                                                        "protocol.yaml"]
    r = Session.open_existing(s.path, clock=VirtualClock(2.5), utc=lambda: WHEN)
    assert r.manifest["status"] == "completed"
    r.journal("operator", "resumed", note="after a cable check")
    lines = [json.loads(x) for x in (s.path / "journal.jsonl").read_text().splitlines()]
    assert [x["event"] for x in lines] == ["resumed"]
    assert lines[0]["source"] == "operator" and lines[0]["note"] == "after a cable check"
    assert lines[0]["utc"] == "2026-03-04T05:06:07.000Z" and lines[0]["t"] == 2.5
    with pytest.raises(ValueError, match="journal source"):
        r.journal("nobody", "x")


def test_trial_csv_has_thesis_columns_first_and_round_trips(tmp_path, protocol):
    s = _make(tmp_path, protocol)
    with s.trial_writer(3, "user_study", "C4") as w:
        w.write(_record(0.01), phase="user_study", trial=3, controller="C4")
        w.write(_record(0.02, F_r=None, sample=False), phase="user_study", trial=3, controller="C4")
    path = s.path / "03-user_study-C4.csv"
    rows = list(csv.reader(path.open()))
    assert rows[0] == TRIAL_COLUMNS + CLOCK_COLUMNS  # the clock columns after all the others
    assert rows[0][:5] == ["FSR1", "FSR2", "FSR3", "q_output", "q_ref"]
    first = dict(zip(rows[0], rows[1], strict=True))
    assert float(first["FSR1"]) + float(first["FSR2"]) == float(first["F_h"])
    assert (first["q_ref"], first["contact"], first["F_r"], first["FSR1_raw"]) == (
        "1234", "1", "17.4", "500")
    second = dict(zip(rows[0], rows[2], strict=True))
    assert second["F_r"] == "" and second["seq"] == "" and second["controller"] == "C4"
    assert second["t_board_s"] == second["t_sample_s"] == ""  # no sample: no sample time


def test_rows_reach_the_file_within_100ms_of_clock_time(tmp_path, protocol):
    clock = VirtualClock()
    s = _make(tmp_path, protocol, clock)
    w = s.trial_writer(1, "step", extra_columns=["delay_s"])
    path = s.path / "01-step.csv"
    for k in range(30):
        clock.advance(0.01)
        w.write(_record(clock.now()), phase="step", trial=1, controller=None, extra=[0.12])
        # at most 100 ms of rows may still sit in the buffer
        on_disk = len(path.read_text().splitlines()) - 1
        assert on_disk >= k + 1 - 10
    w.close()
    assert len(path.read_text().splitlines()) == 31 and w.rows == 30
    assert path.read_text().splitlines()[0].endswith(",delay_s,t_board_s,t_sample_s")
    with pytest.raises(ValueError, match="2 values for 20 columns"):
        s.trial_writer(2, "step", extra_columns=["delay_s"]).write_row([1, 2])


def test_redone_trial_moves_the_old_file_aside_never_overwrites(tmp_path, protocol):
    s = _make(tmp_path, protocol)
    for attempt in range(3):
        with s.trial_writer(5, "step") as w:
            w.write_row([attempt] * len(w.columns))
    names = sorted(p.name for p in s.path.glob("05-*"))
    assert names == ["05-step-interrupted-1.csv", "05-step-interrupted-2.csv", "05-step.csv"]
    assert (s.path / "05-step-interrupted-1.csv").read_text().splitlines()[1].startswith("0,")
    assert (s.path / "05-step.csv").read_text().splitlines()[1].startswith("2,")


def test_responses_are_appended_and_validated(tmp_path, protocol):
    s = _make(tmp_path, protocol)
    s.append_response(1, "C2", {"Q1": 4, "Q2": 3, "Q3": 3, "Q4": 5, "Q5": 2}, phase="user_study")
    s.append_response(2, "C4", {"Q1": 5, "Q2": 5, "Q3": 6, "Q4": 4, "Q5": 4}, phase="user_study")
    rows = list(csv.reader((s.path / "responses-user_study.csv").open()))
    assert rows[0] == ["participant", "trial", "controller", "Q1", "Q2", "Q3", "Q4", "Q5",
                       "time_utc"]
    assert rows[2][:8] == ["P01", "2", "C4", "5", "5", "6", "4", "4"]
    with pytest.raises(ValueError, match="Q3=8"):
        s.append_response(3, "C1", {"Q1": 4, "Q2": 3, "Q3": 8, "Q4": 5, "Q5": 2},
                          phase="user_study")
    with pytest.raises(ValueError, match="exactly"):
        s.append_response(3, "C1", {"Q1": 4}, phase="user_study")
