"""Where each participant stands, read from the roster, the study journal and the session
manifests (never from memory): not started, running, aborted, completed, withdrawn, or
missing data (a session the journal recorded, or a trial file, is gone; a
session that never began, and removed its own empty folder, is not missing)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.protocol.registry import Registry, or_installed
from orchestrator.study.lock import live_holder
from orchestrator.study.roster import Study

RUNNING_STATES = ("created", "running", "resuming")


@dataclass
class SessionInfo:
    """One session folder of a participant, as its manifest says."""

    path: Path
    status: str
    trials_done: int
    trials_total: int
    q0: int | None
    started_utc: str | None
    ended_utc: str | None
    reason: str | None
    missing_files: list[str] = field(default_factory=list)
    order: list[str] = field(default_factory=list)  # the user-study controllers as scheduled

    def to_json(self) -> dict[str, Any]:
        return {"path": str(self.path), "status": self.status, "trials_done": self.trials_done,
                "trials_total": self.trials_total, "q0": self.q0,
                "started_utc": self.started_utc, "ended_utc": self.ended_utc,
                "reason": self.reason, "missing_files": self.missing_files}


@dataclass
class ParticipantState:
    """One roster row with what the files say."""

    id: str
    status: str  # not started | running | aborted | completed | withdrawn | missing data
    sessions: list[SessionInfo]
    trials_done: int
    trials_total: int
    q0: int | None
    started_utc: str | None
    ended_utc: str | None
    controller_order: list[str]
    note: str = ""  # why: the withdrawal reason, the missing folder, the abort reason
    resume: Path | None = None  # the interrupted session to continue

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "status": self.status,
                "sessions": [str(s.path) for s in self.sessions],
                "trials_done": self.trials_done, "trials_total": self.trials_total,
                "q0": self.q0, "started_utc": self.started_utc, "ended_utc": self.ended_utc,
                "controller_order": list(self.controller_order), "note": self.note,
                "session_details": [s.to_json() for s in self.sessions]}


def read_session(folder: Path, reg: Registry) -> SessionInfo | None:
    """A session folder's state, None when its manifest cannot be read (``reg``: whose kinds
    declare the counterbalanced conditions)."""
    try:
        m = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    schedule = m.get("schedule") or {}
    trials = schedule.get("trials", []) if isinstance(schedule, dict) else schedule
    done = sorted(int(i) for i in m.get("completed_trials") or [])
    missing = [f"trial {i}" for i in done if not any(
        "-interrupted-" not in f.name for f in folder.glob(f"{i:02d}-*.csv"))]
    q0 = m.get("q0")
    order = [str(t.get("controller")) for t in trials
             if isinstance(t, dict) and reg.counterbalanced(t.get("kind"))]
    return SessionInfo(folder, str(m.get("status", "?")), len(done), len(trials),
                       q0 if isinstance(q0, int) else None, m.get("started_utc"),
                       m.get("ended_utc"), m.get("reason"), missing, order)


def participant_states(study: Study, reg: Registry | None = None, *,
                       holding_lock: bool = False) -> list[ParticipantState]:
    """Every roster participant's state, in roster order. A session left mid-run is
    ``running`` while another process holds the study lock, else ``aborted``;
    ``holding_lock`` says the caller holds it (so such a session is its to resume); ``reg``:
    the command's registry (left out: the installed)."""
    kinds = or_installed(reg)
    recorded: dict[str, list[str]] = {}
    events = study.read_journal()
    for e in events:
        if e.get("event") == "session_started" and e.get("session"):
            recorded.setdefault(str(e.get("participant")), []).append(str(e["session"]))
    unstarted = never_started(events)
    running = not holding_lock and live_holder(study.path) is not None
    out = []
    for p in study.participants:
        folders = sorted(f.parent for f in (study.sessions_root / p.id).glob("*/manifest.json"))
        sessions = [s for s in (read_session(f, kinds) for f in folders) if s is not None]
        gone = [s for s in dict.fromkeys(recorded.get(p.id, []))
                if s not in unstarted and not (study.path / s).is_dir()]
        last = sessions[-1] if sessions else None
        total = last.trials_total if last else study.trials_per_participant
        st = ParticipantState(
            p.id, "not started", sessions, last.trials_done if last else 0, total,
            last.q0 if last else None, sessions[0].started_utc if sessions else None,
            last.ended_utc if last else None, list(p.order))
        if p.status == "withdrawn":
            st.status, st.note = "withdrawn", p.withdrawn_reason or ""
        elif last is not None and last.status == "completed" and not last.missing_files:
            st.status = "completed"
        elif gone or (last is not None and last.missing_files):
            st.status = "missing data"
            st.note = ("session folder deleted: " + ", ".join(gone) if gone or last is None else
                       f"{last.path.name}: files missing for " + ", ".join(last.missing_files))
        elif last is not None and last.status in RUNNING_STATES and running:
            st.status = "running"
        elif last is not None:
            st.status = "aborted"
            st.note = last.reason or ("interrupted (the process ended without closing the "
                                      "session)" if last.status in RUNNING_STATES else "")
            st.resume = last.path
        if last is not None and last.order and p.order and last.order != p.order:
            # e.g. a session started by hand with `handshake run` into the study's folder
            st.note = (st.note + "; " if st.note else "") + (
                f"{last.path.name} ran {' '.join(last.order)}, not the frozen order")
        out.append(st)
    return out


def never_started(events: list[dict[str, Any]]) -> set[str]:
    """The journaled sessions that never began: every end recorded for them says "not
    started" (a port that did not open, a refused checklist) and none kept its folder. The
    run removed such a folder itself, as it held nothing, so its absence is not lost data."""
    ends: dict[str, list[dict[str, Any]]] = {}
    for e in events:
        if e.get("event") == "session_ended" and e.get("session"):
            ends.setdefault(str(e["session"]), []).append(e)
    return {s for s, es in ends.items()
            if all(e.get("status") == "not started" and not e.get("folder_kept") for e in es)}


def next_participant(states: list[ParticipantState]) -> ParticipantState | None:
    """The first participant in roster order still to run: an aborted one (to resume) or
    one not started; None when there is nobody."""
    for st in states:
        if st.status in ("aborted", "not started"):
            return st
    return None


def next_step(study: Study, states: list[ParticipantState]) -> str:
    """One line: what the operator should do next."""
    d = study.path
    if any(s.status == "running" for s in states):
        return "a session is running now; wait for it, then check `handshake study status`"
    nxt = next_participant(states)
    if nxt is not None:
        what = (f"resume {nxt.id} at trial {nxt.trials_done + 1} of {nxt.trials_total}"
                if nxt.status == "aborted" else f"run {nxt.id}")
        return (f"next: {what}: handshake study next {d} --hand PORT --sensors PORT "
                f"(or --dry-run)")
    missing = [s.id for s in states if s.status == "missing data"]
    if missing:
        return (f"{', '.join(missing)}: data missing; restore the folder, or record again "
                f"with handshake study next {d} --participant {missing[0]} ...")
    if not any(s.status == "completed" for s in states):
        return ("every participant is withdrawn: there is nothing to analyse (their files "
                "are kept)")
    return f"every participant is done: handshake study analyze {d}"
