"""A session folder as one MCAP file, for Foxglove and the robotics tools that read MCAP.

Topics (JSON messages, each channel with a JSON Schema, so Foxglove opens the file with no
configuration; docs/lab-integration.md lists every field):

- ``/sensors``: one message per trial-CSV row: FSR1-3 and F_h in N, Contact, the raw counts,
  the frame's sequence number and its times (``t_board_s``, ``t_sample_s``; null in sessions
  recorded before the clock fit);
- ``/hand``: one message per row: q_ref, q_output, motor current, F_r, the controller and the
  phase's own columns (``extra``);
- ``/events``: one ``foxglove.Log`` message per ``journal.jsonl`` line (Foxglove's own log
  schema, so its Log panel lists the session's events with their level);
- ``/journal``: the same lines as written, every detail with its JSON type.

The log time of every message is the session clock's ``t`` (the CSV's ``t`` column, the
journal's ``t``) in nanoseconds. ``manifest.json`` is the file's metadata record
``manifest`` (one JSON-encoded value per key, text too, so a participant id such as ``1234``
decodes as the text it is), ``protocol.yaml`` (and the answers,
``responses-<phase>.csv`` or an older session's ``responses.csv``) are attachments.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator import __version__

PIP_HINT = "pip install 'handshake-orchestrator[mcap]'  (in a checkout: pip install mcap)"
NS = 1_000_000_000
SENSOR_FIELDS = ("FSR1", "FSR2", "FSR3", "F_h", "contact", "FSR1_raw", "FSR2_raw",
                 "FSR3_raw", "seq", "t_board_s", "t_sample_s")  # older sessions: no t_*_s
HAND_FIELDS = ("q_ref", "q_output", "current_mA", "F_r")
ROW_FIELDS = ("t", "trial", "phase", "file")  # on both topics, to join them back
KNOWN = set(SENSOR_FIELDS) | set(HAND_FIELDS) | set(ROW_FIELDS) | {"controller"}

_NUM = {"type": ["number", "null"]}
_INT = {"type": ["integer", "null"]}
_ROW = {"t": {"type": "number", "description": "session clock, s"},
        "trial": {"type": "integer"}, "phase": {"type": "string"},
        "file": {"type": "string", "description": "the trial CSV the row is from"}}


def _schema(title: str, props: dict[str, Any], required: list[str]) -> bytes:
    return json.dumps({"$schema": "https://json-schema.org/draft/2020-12/schema",
                       "title": title, "type": "object", "properties": props,
                       "required": required}).encode()


SCHEMAS: dict[str, tuple[str, bytes]] = {
    "/sensors": ("handshake.Sensors", _schema("handshake.Sensors", {
        **_ROW,
        **{k: {**_NUM, "description": "N"} for k in ("FSR1", "FSR2", "FSR3", "F_h")},
        "contact": {"type": "integer", "description": "1 when an FSR reads at least the "
                                                     "contact threshold"},
        **{k: {**_INT, "description": "ADC counts"} for k in ("FSR1_raw", "FSR2_raw",
                                                              "FSR3_raw")},
        "seq": _INT,
        "t_board_s": {**_NUM, "description": "the board's own clock, s"},
        "t_sample_s": {**_NUM, "description": "when the board took the sample, on the "
                                              "session clock (the clock fit), s"},
    }, ["t", "trial", "FSR1", "FSR2", "FSR3", "F_h"])),
    "/hand": ("handshake.Hand", _schema("handshake.Hand", {
        **_ROW,
        "q_ref": {"type": "integer", "description": "commanded closure, ticks"},
        "q_output": {"type": "integer", "description": "measured closure, ticks"},
        "current_mA": {"type": "integer", "description": "motor current, mA"},
        "F_r": {**_NUM, "description": "the controller's robot force, N (null: none)"},
        "controller": {"type": ["string", "null"]},
        "extra": {"type": "object", "description": "the phase's own CSV columns"},
    }, ["t", "trial", "q_ref", "q_output", "current_mA"])),
    "/events": ("foxglove.Log", _schema("foxglove.Log", {
        "timestamp": {"type": "object", "title": "time", "description": "session clock",
                      "properties": {"sec": {"type": "integer", "minimum": 0},
                                     "nsec": {"type": "integer", "minimum": 0,
                                              "maximum": NS - 1}}},
        "level": {"type": "integer", "minimum": 0, "maximum": 5,
                  "description": "0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
        "message": {"type": "string", "description": "the event and its details"},
        "name": {"type": "string", "description": "the journal source"},
        "file": {"type": "string"}, "line": {"type": "integer", "minimum": 0},
    }, ["timestamp", "level", "message", "name", "file", "line"])),
    "/journal": ("handshake.Event", _schema("handshake.Event", {
        "t": {"type": "number", "description": "session clock, s"},
        "utc": {"type": "string"}, "source": {"type": "string"}, "event": {"type": "string"},
    }, ["t", "source", "event"])),
}
INFO, WARNING, ERROR = 2, 3, 4  # foxglove.LogLevel
_NOT_DETAILS = ("t", "utc", "source", "event")


class ExportError(Exception):
    """The session cannot be exported; the message says what and where."""


@dataclass
class ExportSummary:
    """What went into one MCAP file."""

    path: Path
    rows: int
    events: int


def load_mcap_writer() -> Any:
    """``mcap.writer``, or ExportError naming the ``pip install``."""
    try:
        from mcap import writer
    except ImportError as exc:
        raise ExportError(f"--to mcap needs the mcap extra ({exc}); install it with: "
                          f"{PIP_HINT}") from None
    return writer


def _value(text: str | None) -> Any:
    """A CSV cell as the number it holds, None when empty (or missing: a row torn by a power
    loss), else the text."""
    if text is None or text == "":
        return None
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def trial_files(session: Path) -> list[Path]:
    """The trial CSVs (redone trials' earlier files too), in name order."""
    return sorted(p for p in session.glob("[0-9][0-9]-*.csv"))


def rows(session: Path) -> Iterator[tuple[dict[str, Any], dict[str, Any]]]:
    """(``/sensors`` message, ``/hand`` message) for every trial row, file by file."""
    for path in trial_files(session):
        with open(path, newline="", encoding="utf-8") as f:
            for rec in csv.DictReader(f):
                v = {k: _value(x) for k, x in rec.items() if k is not None}
                if not isinstance(v.get("t"), float | int):
                    continue  # a torn last row without its time: nothing to place
                trial = v.get("trial") if isinstance(v.get("trial"), int) else int(path.name[:2])
                base = {"t": v["t"], "trial": trial, "phase": rec.get("phase") or "",
                        "file": path.name}
                yield ({**base, **{k: v.get(k) for k in SENSOR_FIELDS}},
                       {**base, **{k: v.get(k) for k in HAND_FIELDS},
                        "controller": rec.get("controller") or None,
                        "extra": {k: x for k, x in v.items() if k not in KNOWN}})


def journal(session: Path) -> Iterator[dict[str, Any]]:
    """The journal lines (a torn last line, from a power loss, is skipped)."""
    path = session / "journal.jsonl"
    if not path.is_file():
        return
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            value = json.loads(line)
        except ValueError:
            continue
        if isinstance(value, dict):
            yield value


def log_level(line: dict[str, Any]) -> int:
    """The foxglove.LogLevel of a journal line: errors for failures and runs that did not
    complete, warnings for the safety envelope (a trip, whoever caused it), anything refused
    or dropped, and what the panel warns of (a listened LSL stream not found or lost)."""
    event = str(line.get("event", ""))
    if "failed" in event or "emergency" in event or (
            event == "run_ended" and line.get("status") not in (None, "completed")):
        return ERROR
    if line.get("source") == "safety" or event == "trip" or event.endswith(
            ("_refused", "_dropped", "_unavailable", "ignored_trigger", "_lost", "_not_found")):
        return WARNING
    return INFO


def log_message(line: dict[str, Any], number: int) -> dict[str, Any]:
    """Journal line ``number`` (from 1) as a foxglove.Log message: the event, then its details
    as ``key=value`` (values as JSON)."""
    ns = _ns(line.get("t", 0.0))
    details = " ".join(f"{k}={json.dumps(v, default=str)}" for k, v in line.items()
                       if k not in _NOT_DETAILS)
    return {"timestamp": {"sec": ns // NS, "nsec": ns % NS}, "level": log_level(line),
            "message": f"{line.get('event', '')} {details}".rstrip(),
            "name": str(line.get("source", "")), "file": "journal.jsonl", "line": number}


def is_session(path: Path) -> bool:
    """Whether ``path`` is a session folder (it holds ``manifest.json``)."""
    return (Path(path) / "manifest.json").is_file()


def read_manifest(session: Path) -> dict[str, Any]:
    """The session's manifest, or ExportError saying what is wrong with it."""
    session = Path(session)
    manifest_path = session / "manifest.json"
    if not manifest_path.is_file():
        raise ExportError(f"{session}: not a session folder (no manifest.json)")
    try:
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
    except ValueError as exc:
        raise ExportError(f"{manifest_path}: not valid JSON ({exc})") from None
    except OSError as exc:
        raise ExportError(f"{manifest_path}: cannot read: {exc.strerror or exc}") from None
    if not isinstance(manifest, dict):
        raise ExportError(f"{manifest_path}: not a session manifest (a JSON object)")
    return manifest


def export_session(session: Path, out: Path,
                   progress: Callable[[int], None] | None = None) -> ExportSummary:
    """Write ``session`` as the MCAP file ``out`` (refused if ``out`` exists)."""
    session = Path(session)
    manifest = read_manifest(session)
    writer_mod = load_mcap_writer()
    n_rows = n_events = 0
    try:
        f = open(out, "xb")  # noqa: SIM115 - closed below; "x": never overwrite an export
    except FileExistsError:
        raise ExportError(f"{out}: exists; remove it or choose another --out") from None
    try:
        w = writer_mod.Writer(f)
        w.start(profile="", library=f"handshake {__version__}")
        ch = {}
        for topic, (name, data) in SCHEMAS.items():
            sid = w.register_schema(name=name, encoding="jsonschema", data=data)
            ch[topic] = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        for sensors, hand in rows(session):
            t = _ns(sensors["t"])
            w.add_message(ch["/sensors"], t, _json(sensors), t, n_rows)
            w.add_message(ch["/hand"], t, _json(hand), t, n_rows)
            n_rows += 1
            if progress is not None and n_rows % 1000 == 0:
                progress(1000)
        for line in journal(session):
            t = _ns(line.get("t", 0.0))
            n_events += 1
            w.add_message(ch["/events"], t, _json(log_message(line, n_events)), t, n_events)
            w.add_message(ch["/journal"], t, _json(line), t, n_events)
        if manifest.get("participant") is not None:  # an id is text, even one of digits
            manifest["participant"] = str(manifest["participant"])
        w.add_metadata("manifest", {k: json.dumps(v, default=str) for k, v in manifest.items()})
        answers = sorted(session.glob("responses*.csv"))  # one per questionnaire phase
        for name, media in (("protocol.yaml", "application/yaml"),
                            *((a.name, "text/csv") for a in answers)):
            p = session / name
            if p.is_file():
                w.add_attachment(create_time=0, log_time=0, name=name, media_type=media,
                                 data=p.read_bytes())
        w.finish()
    except BaseException:
        f.close()
        Path(out).unlink(missing_ok=True)  # no half-written export left behind
        raise
    f.close()
    return ExportSummary(Path(out), n_rows, n_events)


def _ns(t: Any) -> int:
    return max(0, round(float(t) * NS))


def _json(d: dict[str, Any]) -> bytes:
    return json.dumps(d, separators=(",", ":"), default=str).encode()
