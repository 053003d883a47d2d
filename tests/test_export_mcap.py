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

    by_topic: dict[str, list] = {"/sensors": [], "/hand": [], "/events": []}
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
    assert [b for _lt, b in by_topic["/events"]] == lines
    assert [lt for lt, _ in by_topic["/events"]] == [round(e["t"] * 1e9) for e in lines]

    (manifest,) = [m for m in meta if m.name == "manifest"]
    stored = json.loads((session / "manifest.json").read_text())
    assert json.loads(manifest.metadata["schedule"]) == stored["schedule"]
    assert manifest.metadata["participant"] == stored["participant"]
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
