"""Creating a study from a protocol, and checking that the protocol is still the one the
study was created with (its SHA-256), before anything runs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from orchestrator.spec.bounds import MAX_PARTICIPANTS
from orchestrator.study.design import DESIGNS, order_sha256, participant_orders
from orchestrator.study.roster import (
    SESSIONS_DIR,
    Participant,
    Study,
    StudyError,
    is_study,
    load_study,
    utc_now,
)


def load_protocol_or_refuse(path: str | Path, registry: Any = None) -> Any:
    """The validated protocol, or StudyError with its problems (file:line:col)."""
    from orchestrator.run.launch import LaunchError, load_checked_protocol

    try:
        return load_checked_protocol(path, registry)
    except LaunchError as exc:
        raise StudyError(str(exc)) from None


def user_study_phase(protocol: Any) -> Any | None:
    """The protocol's one phase whose kind declares the conditions a study counterbalances
    (``Roles.conditions``; None without one); more than one is refused."""
    phases = [p for p, kind in zip(protocol.phases, protocol.kinds, strict=True)
              if kind.roles.conditions]  # the kinds resolved when the protocol was built
    if len(phases) > 1:
        names = ", ".join(f"{p.name} ({p.kind})" for p in phases)
        raise StudyError(f"{protocol.path}: a study counterbalances the conditions of one "
                         f"phase, this protocol has {len(phases)}: {names}; split it into one "
                         "protocol per study")
    return phases[0] if phases else None


def participant_ids(n: int, prefix: str) -> list[str]:
    """``P01`` ... ``P<n>``: zero-padded to at least two digits."""
    width = max(2, len(str(n)))
    return [f"{prefix}{i:0{width}d}" for i in range(1, n + 1)]


def create_study(study_dir: Path, protocol_path: str | Path, n: int, *, prefix: str = "P",
                 design: str = "williams", seed: int | None = None,
                 registry: Any = None) -> Study:
    """Check everything, then write ``study.yaml``, ``sessions/`` and the journal's first
    event. Nothing is written when a check fails."""
    from orchestrator.protocol.schedule import build_schedule
    from orchestrator.study.roster import ID_RE

    study_dir = Path(study_dir)
    if is_study(study_dir):
        raise StudyError(f"{study_dir}: already holds a study (study.yaml); choose a new folder "
                         "or continue this one with `handshake study status`")
    if design not in DESIGNS:
        raise StudyError(f"--design {design!r} unknown; allowed: {', '.join(DESIGNS)}")
    if not 1 <= n <= MAX_PARTICIPANTS:
        raise StudyError(f"--participants {n}: allowed 1 to {MAX_PARTICIPANTS}")
    ids = participant_ids(n, prefix)
    if not ID_RE.match(ids[-1]):
        raise StudyError(f"--prefix {prefix!r} makes ids like {ids[-1]!r}; allowed: letters, "
                         "digits, '_' or '-', 32 characters in all")
    if study_dir.exists() and not study_dir.is_dir():
        raise StudyError(f"{study_dir}: exists and is not a folder")
    protocol = load_protocol_or_refuse(protocol_path, registry)
    phase = user_study_phase(protocol)
    if phase is None:
        raise StudyError(f"{protocol_path}: no user_study phase (nor another kind that "
                         "declares conditions), so there is no controller order to "
                         "counterbalance; give a protocol with one (e.g. "
                         "protocols/user_study.yaml), or run this one with `handshake run`")
    controllers = list(phase.controllers)
    reps = int(phase.repetitions)
    orders = participant_orders(design, controllers, reps, ids, seed=seed,
                                phase_order=phase.order, phase_seed=phase.seed)
    total = len(build_schedule(protocol, ids[0], controller_order=orders[ids[0]]).trials)
    study = Study(
        path=study_dir, protocol_file=str(Path(protocol_path).resolve()),
        protocol_sha256=protocol.sha256, protocol_name=protocol.name, design=design, seed=seed,
        controllers=controllers, repetitions=reps, trials_per_participant=total,
        participants=[Participant(p, orders[p], order_sha256(p, orders[p])) for p in ids],
        created_utc=utc_now(),
    )
    (study_dir / SESSIONS_DIR).mkdir(parents=True, exist_ok=True)
    study.save()
    study.journal("study_created", protocol=study.protocol_file, sha256=protocol.sha256,
                  design=design, seed=seed, participants=ids)
    return study


def checked_protocol(study: Study, accept_reason: str | None = None,
                     registry: Any = None) -> Any:
    """The study's protocol, refused (exit 2) when its SHA-256 changed, unless
    ``accept_reason`` is given: then the old and new hash and the reason go to the journal
    and the roster takes the new hash. The controllers must still match the design."""
    protocol = load_protocol_or_refuse(study.protocol_file, registry)
    if protocol.sha256 != study.protocol_sha256 and not accept_reason:
        raise StudyError(
            f"{study.protocol_file}: its SHA-256 ({protocol.sha256[:12]}...) no longer matches "
            f"{study.file} ({study.protocol_sha256[:12]}...): the protocol changed since the "
            "study began; restore it, or pass --accept-protocol-change REASON")
    phase = user_study_phase(protocol)
    have = (list(phase.controllers), int(phase.repetitions)) if phase else ([], 0)
    if sorted(have[0]) != sorted(study.controllers) or have[1] != study.repetitions:
        raise StudyError(
            f"{study.protocol_file}: its user study has controllers {have[0]} x {have[1]}, but "
            f"the study's orders were made for {study.controllers} x {study.repetitions}; "
            "restore the protocol or start a new study")
    return protocol


def accept_protocol_change(study: Study, protocol: Any, reason: str) -> None:
    """Record an accepted protocol change (call with the study lock held)."""
    if protocol.sha256 == study.protocol_sha256:
        return
    study.journal("protocol_change_accepted", old_sha256=study.protocol_sha256,
                  new_sha256=protocol.sha256, reason=reason, file=study.protocol_file)
    study.protocol_history.append({"sha256": study.protocol_sha256, "until_utc": utc_now(),
                                   "reason": reason})
    study.protocol_sha256 = protocol.sha256
    study.save()


def reload(study: Study) -> Study:
    """The roster as it is on disk now."""
    return load_study(study.path)
