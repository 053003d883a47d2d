"""``handshake export --to mcap``: read back with mcap's own reader, every trial row and
journal event is there, in order, with the same values; the manifest is the metadata and the
protocol an attachment; each channel is JSON with a JSON Schema (what Foxglove needs)."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pandas as pd
import pytest

from orchestrator.cli import main

mcap_reader = pytest.importorskip("mcap.reader",
                                  reason="pip install 'handshake-orchestrator[mcap]'")
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("mcap")
    assert main(["dry-run", str(ROOT / "protocols/step.yaml"), "--sessions",
                 str(root), "--quiet"]) == 0
    (found,) = root.glob("*/*")
    return found


def _read(path: Path):
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f)
        msgs = [(c.topic, s, c, m) for s, c, m in reader.iter_messages(log_time_order=False)]
        meta = list(reader.iter_metadata())
        att = list(reader.iter_attachments())
    return msgs, meta, att


def test_every_row_and_event_reads_back_in_order(session: Path, tmp_path: Path,
                                                 capsys) -> None:
    out = tmp_path / "s.mcap"
    assert main(["export", str(session), "--to", "mcap", "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    msgs, meta, att = _read(out)
    files = sorted(session.glob("[0-9][0-9]-*.csv"))
    csv = pd.concat([pd.read_csv(f).assign(file=f.name) for f in files], ignore_index=True)
    lines = [json.loads(x) for x in (session / "journal.jsonl").read_text().splitlines()]

    by_topic: dict[str, list] = {"/sensors": [], "/hand": [], "/events": [], "/journal": []}
    validators: dict[int, jsonschema.Draft202012Validator] = {}
    for topic, schema, channel, m in msgs:
        assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
        body = json.loads(m.data)
        if schema.id not in validators:
            validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
        validators[schema.id].validate(body)
        by_topic[topic].append((m.log_time, body))
    assert len(by_topic["/sensors"]) == len(by_topic["/hand"]) == len(csv) >= 4000
    for (lt, s), (_lt, h), (_i, row) in zip(by_topic["/sensors"], by_topic["/hand"],
                                           csv.iterrows(), strict=True):
        assert lt == round(row["t"] * 1e9) and s["t"] == row["t"] == h["t"]
        assert s["file"] == row["file"] and s["trial"] == row["trial"]
        for k in ("FSR1", "FSR2", "FSR3", "F_h", "contact", "seq"):
            assert s[k] == row[k], k
        for k in ("q_ref", "q_output", "current_mA"):
            assert h[k] == row[k], k
        assert (h["F_r"] is None) == pd.isna(row["F_r"])
        if h["F_r"] is not None:
            assert h["F_r"] == row["F_r"]
    times = [lt for lt, _ in by_topic["/sensors"]]
    assert times == sorted(times)
    assert [b for _lt, b in by_topic["/journal"]] == lines
    assert [lt for lt, _ in by_topic["/journal"]] == [round(e["t"] * 1e9) for e in lines]
    assert [lt for lt, _ in by_topic["/events"]] == [round(e["t"] * 1e9) for e in lines]

    (manifest,) = [m for m in meta if m.name == "manifest"]
    stored = json.loads((session / "manifest.json").read_text())
    assert {k: json.loads(v) for k, v in manifest.metadata.items()} == stored
    (protocol,) = [a for a in att if a.name == "protocol.yaml"]
    assert protocol.data == (session / "protocol.yaml").read_bytes()


def test_export_refuses_bad_input_with_one_line(session: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "x.mcap"
    assert main(["export", str(session), "--to", "mcap", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["export", str(session), "--to", "mcap", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["export", str(tmp_path), "--to", "mcap"]) == 2
    assert "not a session folder" in capsys.readouterr().err
    assert main(["export", str(session), str(session), "--to", "mcap", "--out",
                 str(out)]) == 2


def test_a_row_torn_by_a_power_loss_is_exported_as_far_as_it_goes(session: Path,
                                                                   tmp_path: Path) -> None:
    import shutil

    copy = tmp_path / session.name
    shutil.copytree(session, copy)
    last = sorted(copy.glob("[0-9][0-9]-*.csv"))[-1]
    text = last.read_text()
    last.write_text(text[: text.rstrip("\n").rfind("\n") + 1] + "1.5,2.5,0.0,900,90")
    out = tmp_path / "torn.mcap"
    assert main(["export", str(copy), "--to", "mcap", "--out", str(out)]) == 0
    msgs, _meta, _att = _read(out)
    rows = sum(len(f.read_text().splitlines()) - 1 for f in copy.glob("[0-9][0-9]-*.csv"))
    # the torn row has no t: everything before it is there
    assert sum(1 for topic, *_ in msgs if topic == "/sensors") == rows - 1


# Foxglove's well-known log schema, as its documentation gives it: the Log panel shows a
# channel whose schema is named foxglove.Log and whose messages have these fields.
FOXGLOVE_LOG_FIELDS = {"timestamp": dict, "level": int, "message": str, "name": str,
                       "file": str, "line": int}


def test_events_are_foxglove_log_messages_the_log_panel_shows(session: Path,
                                                             tmp_path: Path) -> None:
    out = tmp_path / "log.mcap"
    assert main(["export", str(session), "--to", "mcap", "--out", str(out)]) == 0
    msgs, _meta, _att = _read(out)
    events = [(schema, channel, json.loads(m.data), m.log_time)
              for topic, schema, channel, m in msgs if topic == "/events"]
    lines = [json.loads(x) for x in (session / "journal.jsonl").read_text().splitlines()]
    assert len(events) == len(lines) > 0
    for number, ((schema, channel, body, log_time), line) in enumerate(zip(events, lines,
                                                                           strict=True), 1):
        assert schema.name == "foxglove.Log" and schema.encoding == "jsonschema"
        assert channel.message_encoding == "json"
        assert set(body) == set(FOXGLOVE_LOG_FIELDS)
        for field, kind in FOXGLOVE_LOG_FIELDS.items():
            assert isinstance(body[field], kind), field
        assert set(body["timestamp"]) == {"sec", "nsec"}
        assert body["timestamp"]["sec"] * 10**9 + body["timestamp"]["nsec"] == log_time
        assert 0 <= body["timestamp"]["nsec"] < 10**9
        assert body["level"] in range(6)
        assert body["message"].startswith(line["event"])
        assert body["name"] == line["source"]
        assert (body["file"], body["line"]) == ("journal.jsonl", number)
    ended = [b for _s, _c, b, _t in events if b["message"].startswith("run_ended")]
    assert ended and ended[0]["level"] == 2  # INFO: a completed run


def test_the_log_level_says_what_went_wrong() -> None:
    from orchestrator.lab.export_mcap import log_message

    def level(**line) -> int:
        return log_message({"t": 1.25, "source": "machine", **line}, 1)["level"]

    assert level(event="run_ended", status="completed") == 2
    assert level(event="run_ended", status="aborted", reason="emergency x") == 4
    assert level(event="emergency_stop") == 4
    assert level(event="lsl_failed", source="lsl") == 4
    assert level(event="sensor_lost", source="safety") == 3
    assert level(event="checklist_refused", source="operator") == 3
    msg = log_message({"t": 1.25, "source": "machine", "event": "trial_ended", "trial": 3,
                       "completed": True}, 7)
    assert msg["message"] == "trial_ended trial=3 completed=true"
    assert msg["timestamp"] == {"sec": 1, "nsec": 250_000_000}


def test_a_trip_and_what_the_panel_warns_of_are_log_warnings() -> None:
    from orchestrator.lab.export_mcap import log_message

    def level(**line) -> int:
        return log_message({"t": 1.25, **line}, 1)["level"]

    assert level(event="trip", source="operator", reason="interrupted (SIGTERM)") == 3
    assert level(event="lsl_listen_not_found", source="lsl", stream="EMG-trigers") == 3
    assert level(event="lsl_stream_lost", source="lsl", stream="EMG-triggers") == 3
    assert level(event="lsl_stream_back", source="lsl", stream="EMG-triggers") == 2
    assert level(event="external_marker", source="lsl", marker="trigger-7") == 2


def test_a_participant_id_of_digits_reads_back_as_text(tmp_path: Path) -> None:
    root = tmp_path / "sessions"
    assert main(["dry-run", str(ROOT / "protocols/step.yaml"), "--sessions", str(root),
                 "--participant", "1234", "--quiet"]) == 0
    (found,) = root.glob("1234/*")
    out = tmp_path / "p.mcap"
    assert main(["export", str(found), "--to", "mcap", "--out", str(out)]) == 0
    _msgs, meta, _att = _read(out)
    (manifest,) = [m for m in meta if m.name == "manifest"]
    assert json.loads(manifest.metadata["participant"]) == "1234"
    schedule = json.loads(manifest.metadata["schedule"])
    assert schedule["participant"] == "1234"


def _participant_folder(session: Path, tmp_path: Path) -> tuple[Path, list[Path]]:
    """A participant's folder as a lab has it: two sessions and the stored ``q0.json``."""
    import shutil

    folder = tmp_path / "sessions" / "P07"
    copies = [folder / f"2026031{i}T101500Z-step" for i in (2, 3)]
    for copy in copies:
        shutil.copytree(session, copy, ignore=shutil.ignore_patterns("*.mcap"))
    (folder / "q0.json").write_text('{"q0": 4200, "method": "auto"}\n')
    return folder, copies


def test_a_participant_glob_exports_its_sessions_and_skips_q0_json_with_a_note(
        session: Path, tmp_path: Path, capsys) -> None:
    folder, copies = _participant_folder(session, tmp_path)
    everything = sorted(folder.iterdir())  # what the shell makes of sessions/P07/*
    assert everything[-1].name == "q0.json"
    assert main(["export", *map(str, everything), "--to", "mcap"]) == 0
    out, err = capsys.readouterr()
    written = [c / f"{c.name}.mcap" for c in copies]
    assert out.split() == [str(p) for p in written]
    assert all(p.is_file() for p in written)
    assert f"{folder / 'q0.json'}: skipped, not a session folder" in err


def test_a_bad_argument_anywhere_means_nothing_is_written(session: Path, tmp_path: Path,
                                                         capsys) -> None:
    folder, (first, second) = _participant_folder(session, tmp_path)
    missing = folder / "20260399T000000Z-step"
    assert main(["export", str(first), str(missing), "--to", "mcap"]) == 2
    err = capsys.readouterr().err
    assert f"{missing}: no such file or folder" in err and "nothing was exported" in err
    assert not list(first.glob("*.mcap"))

    (second / f"{second.name}.mcap").write_bytes(b"an earlier export")
    assert main(["export", str(first), str(second), "--to", "mcap"]) == 2
    assert "exists" in capsys.readouterr().err
    assert not list(first.glob("*.mcap"))

    (second / "manifest.json").write_text("{torn")
    (second / f"{second.name}.mcap").unlink()
    assert main(["export", str(first), str(second), "--to", "mcap"]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    assert not list(first.glob("*.mcap")) and not list(second.glob("*.mcap"))


def test_a_participant_folder_given_alone_names_its_sessions(session: Path, tmp_path: Path,
                                                            capsys) -> None:
    folder, _copies = _participant_folder(session, tmp_path)
    assert main(["export", str(folder), "--to", "mcap"]) == 2
    err = capsys.readouterr().err
    assert f"its sessions are {folder}/*" in err
