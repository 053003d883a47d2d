"""The study folder's roster, ``DIR/study.yaml``, and the study journal, ``DIR/journal.jsonl``.

``study.yaml`` is meant to be read and, with care, edited by hand: every problem found on
loading names ``file:line:col`` from the YAML node marks (duplicate or malformed ids, unknown
controllers, an order that no longer matches its frozen hash). Layout::

    DIR/study.yaml      roster, design, protocol file and SHA-256, frozen orders
    DIR/journal.jsonl   one JSON object per study event (created, session started/ended,
                        withdrawn, protocol change accepted, lock taken over, ...)
    DIR/sessions/<id>/<stamp>-<protocol>/   the sessions, as ``handshake run`` writes them
"""

from __future__ import annotations

import json
import os
import re
from collections import Counter
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import yaml

from orchestrator.recording.storage import atomic_write_text
from orchestrator.spec.yamldoc import show
from orchestrator.study.design import DESIGNS, order_sha256

STUDY_FILE = "study.yaml"
JOURNAL_FILE = "journal.jsonl"
SESSIONS_DIR = "sessions"
FORMAT = 1
ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,31}$")
STATUSES = ("active", "withdrawn")

HEADER = """\
# handshake study roster (written by `handshake study init`; `study status` checks it).
# Ids are pseudonyms. Each participant's controller order is frozen: order_sha256 is the
# SHA-256 of "ID:C1,C2,...". An edited order is refused until its order_sha256 line is
# deleted; the next command that writes the roster then records the edit in journal.jsonl.
# Withdraw with `handshake study withdraw DIR ID --reason TEXT` (files are kept).
"""


class StudyError(Exception):
    """Bad input about a study: one line per problem, exit code 2 unless said otherwise."""

    def __init__(self, message: str, exit_code: int = 2) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def utc_now() -> str:
    """Wall-clock UTC for the roster and the journal (human-readable stamps only)."""
    return datetime.now(UTC).isoformat(timespec="seconds").replace("+00:00", "Z")


@dataclass
class Participant:
    """One roster entry."""

    id: str
    order: list[str]
    order_sha256: str | None
    status: str = "active"
    withdrawn_reason: str | None = None
    withdrawn_utc: str | None = None

    def to_yaml(self) -> dict[str, Any]:
        d: dict[str, Any] = {"id": self.id, "status": self.status, "order": list(self.order),
                             "order_sha256": order_sha256(self.id, self.order)}
        if self.status == "withdrawn":
            d["withdrawn"] = {"reason": self.withdrawn_reason, "utc": self.withdrawn_utc}
        return d


@dataclass
class Study:
    """A study folder: the roster and where things go."""

    path: Path
    protocol_file: str
    protocol_sha256: str
    protocol_name: str
    design: str
    seed: int | None
    controllers: list[str]
    repetitions: int
    trials_per_participant: int
    participants: list[Participant]
    created_utc: str = ""
    protocol_history: list[dict[str, Any]] = field(default_factory=list)
    unfrozen: list[str] = field(default_factory=list)  # ids whose order_sha256 was deleted

    @property
    def file(self) -> Path:
        return self.path / STUDY_FILE

    @property
    def sessions_root(self) -> Path:
        return self.path / SESSIONS_DIR

    def participant(self, pid: str) -> Participant:
        """The roster entry of ``pid``, or StudyError naming the known ids."""
        for p in self.participants:
            if p.id == pid:
                return p
        ids = [p.id for p in self.participants]
        shown = ", ".join(ids) if len(ids) <= 6 else f"{ids[0]} ... {ids[-1]}"
        raise StudyError(f"{self.file}: no participant {pid!r} in the roster (ids: {shown})")

    def to_yaml(self) -> dict[str, Any]:
        return {
            "study": FORMAT,
            "created_utc": self.created_utc,
            "protocol": {"file": self.protocol_file, "name": self.protocol_name,
                         "sha256": self.protocol_sha256},
            **({"protocol_history": self.protocol_history} if self.protocol_history else {}),
            "design": {"kind": self.design, "seed": self.seed,
                       "controllers": list(self.controllers), "repetitions": self.repetitions,
                       "trials_per_participant": self.trials_per_participant},
            "participants": [p.to_yaml() for p in self.participants],
        }

    def save(self) -> None:
        """Rewrite ``study.yaml`` atomically; orders whose hash was deleted are re-frozen and
        the acceptance journaled."""
        text = HEADER + yaml.safe_dump(self.to_yaml(), sort_keys=False, default_flow_style=None,
                                       width=200, allow_unicode=True)
        atomic_write_text(self.file, text, prefix=".study-", session_file=False)
        for pid in self.unfrozen:
            p = self.participant(pid)
            self.journal("order_edit_accepted", participant=pid, order=p.order,
                         order_sha256=order_sha256(pid, p.order))
        self.unfrozen = []

    def journal(self, event: str, **details: Any) -> None:
        """Append one event to the study journal (flushed and synced: it is the record)."""
        line = json.dumps({"utc": utc_now(), "event": event, **details}, default=str)
        with (self.path / JOURNAL_FILE).open("a", encoding="utf-8") as f:
            f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())

    def read_journal(self) -> list[dict[str, Any]]:
        """Every study journal event (a torn last line is skipped)."""
        try:
            lines = (self.path / JOURNAL_FILE).read_text(encoding="utf-8").splitlines()
        except OSError:
            return []
        out = []
        for line in lines:
            try:
                out.append(json.loads(line))
            except ValueError:
                continue
        return out


# --------------------------------------------------------------------------- loading


def _at(file: Path, node: yaml.Node, message: str) -> str:
    m = node.start_mark
    return f"{file}:{m.line + 1}:{m.column + 1}: {message}"


def _get(node: yaml.Node, key: str) -> yaml.Node | None:
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            if isinstance(k, yaml.ScalarNode) and k.value == key:
                return v
    return None


def load_study(study_dir: str | Path) -> Study:
    """Read and check ``DIR/study.yaml``; StudyError lists every problem as file:line:col."""
    path = Path(study_dir)
    file = path / STUDY_FILE
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StudyError(f"{path}: not a study folder (no {STUDY_FILE}); create one with "
                         "`handshake study init DIR --protocol FILE --participants N`") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise StudyError(f"{file}: cannot read the roster: {exc}") from None
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{file}:{mark.line + 1}:{mark.column + 1}" if mark else str(file)
        raise StudyError(f"{where}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(data, dict) or root is None:
        raise StudyError(f"{file}:1:1: the roster must be a mapping with protocol, design and "
                         "participants")
    problems: list[str] = []
    proto_n, design_n, people_n = (_get(root, k) for k in ("protocol", "design", "participants"))
    for name, node in (("protocol", proto_n), ("design", design_n)):
        if not isinstance(node, yaml.MappingNode):
            problems.append(_at(file, node or root, f"'{name}' must be a mapping"))
    if not isinstance(people_n, yaml.SequenceNode):
        problems.append(_at(file, people_n or root, "'participants' must be a list"))
    if problems:
        raise StudyError("\n".join(problems))
    assert proto_n is not None and design_n is not None  # mappings, checked above
    assert isinstance(people_n, yaml.SequenceNode)
    proto, design = data["protocol"], data["design"]
    for key in ("file", "sha256"):
        if not isinstance(proto.get(key), str):
            problems.append(_at(file, _get(proto_n, key) or proto_n,
                                f"protocol.{key} must be a string"))
    kind = design.get("kind")
    if kind not in DESIGNS:
        problems.append(_at(file, _get(design_n, "kind") or design_n,
                            f"design.kind {kind!r} unknown; allowed: {', '.join(DESIGNS)}"))
    controllers = design.get("controllers")
    if not (isinstance(controllers, list) and all(isinstance(c, str) for c in controllers)):
        problems.append(_at(file, _get(design_n, "controllers") or design_n,
                            "design.controllers must be a list of controller names"))
        controllers = []
    reps = design.get("repetitions")
    if not isinstance(reps, int) or isinstance(reps, bool) or reps < 0:
        problems.append(_at(file, _get(design_n, "repetitions") or design_n,
                            "design.repetitions must be a whole number"))
        reps = 0
    trials = design.get("trials_per_participant") or 0
    if not isinstance(trials, int) or isinstance(trials, bool) or trials < 0:
        problems.append(_at(file, _get(design_n, "trials_per_participant") or design_n,
                            "design.trials_per_participant must be a whole number (0 or more); "
                            f"it is {show(trials)} (restore the number `study init` wrote)"))
    seed = design.get("seed")
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)):
        problems.append(_at(file, _get(design_n, "seed") or design_n, "design.seed must be a "
                            f"whole number or null; it is {show(seed)}"))
    history = data.get("protocol_history") or []
    if not (isinstance(history, list) and all(isinstance(h, dict) for h in history)):
        problems.append(_at(file, _get(root, "protocol_history") or root, "protocol_history "
                            "must be a list of {sha256, until_utc, reason} entries; it is "
                            f"{show(history)} (restore it from journal.jsonl's "
                            "protocol_change_accepted events)"))
    participants, unfrozen = _participants(file, people_n, data["participants"],
                                           controllers, reps, problems)
    if problems:
        raise StudyError("\n".join(problems))
    return Study(
        path=path, protocol_file=proto["file"], protocol_sha256=proto["sha256"],
        protocol_name=str(proto.get("name", "")), design=kind,
        seed=seed, controllers=list(controllers),
        repetitions=reps, trials_per_participant=trials,
        participants=participants, created_utc=str(data.get("created_utc", "")),
        protocol_history=list(history), unfrozen=unfrozen,
    )


def _participants(file: Path, seq: yaml.SequenceNode, items: list[Any], controllers: list[str],
                  reps: int, problems: list[str]) -> tuple[list[Participant], list[str]]:
    """The checked roster entries, and the ids whose order hash was deleted."""
    out: list[Participant] = []
    unfrozen: list[str] = []
    first_seen: dict[str, yaml.Node] = {}
    want = Counter({c: reps for c in controllers})
    for node, item in zip(seq.value, items, strict=True):
        if not isinstance(item, dict):
            problems.append(_at(file, node, "a participant must be a mapping with id and order"))
            continue
        id_node = _get(node, "id") or node
        pid = item.get("id")
        if not isinstance(pid, str) or not ID_RE.match(pid):
            problems.append(_at(file, id_node, f"participant id {pid!r} is malformed; allowed: "
                                "1-32 letters, digits, '_' or '-', starting with a letter or "
                                "digit (a pseudonym such as P01)"))
            continue
        if pid in first_seen:
            m = first_seen[pid].start_mark
            problems.append(_at(file, id_node, f"duplicate participant id {pid!r} (first at "
                                f"line {m.line + 1}); every id must be unique"))
            continue
        first_seen[pid] = id_node
        order_node = _get(node, "order")
        order = item.get("order")
        if not isinstance(order_node, yaml.SequenceNode) or not isinstance(order, list):
            problems.append(_at(file, order_node or node, f"{pid}: order must be a list of "
                                "controller names"))
            continue
        bad = False
        for el_node, c in zip(order_node.value, order, strict=True):
            if c not in controllers:
                problems.append(_at(file, el_node, f"{pid}: unknown controller {c!r} in the "
                                    f"order; allowed: {', '.join(controllers)}"))
                bad = True
        if not bad and Counter(order) != want:
            problems.append(_at(file, order_node, f"{pid}: the order must hold each of "
                                f"{', '.join(controllers)} exactly {reps} time(s)"))
            bad = True
        frozen = item.get("order_sha256")
        if not bad and frozen is None:
            unfrozen.append(pid)
        elif not bad and frozen != order_sha256(pid, order):
            problems.append(_at(file, order_node, f"{pid}: the order was edited after it was "
                                "frozen (order_sha256 differs); restore it, or delete the "
                                "order_sha256 line to accept the edit"))
        status = item.get("status", "active")
        if status not in STATUSES:
            problems.append(_at(file, _get(node, "status") or node, f"{pid}: status "
                                f"{status!r} unknown; allowed: {', '.join(STATUSES)}"))
        w_given = item.get("withdrawn")
        w = w_given if isinstance(w_given, dict) else {}
        out.append(Participant(pid, [str(c) for c in order], frozen, str(status),
                               w.get("reason"), w.get("utc")))
    return out, unfrozen


def is_study(path: Path) -> bool:
    """Whether ``path`` already holds a study."""
    return (Path(path) / STUDY_FILE).exists()
