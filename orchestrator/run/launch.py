"""Starting a run: load and check the protocol, freeze the schedule, create (or reopen) the
session folder, connect the devices, install the signal handlers, run, and report.

Shared by ``handshake run``, ``handshake dry-run`` and ``handshake resume`` so the three paths
differ only in where the hand, the board and the operator come from.
"""

from __future__ import annotations

import sys
import uuid
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

from hardware.base import Clock, DeviceError, UnsupportedDeviceError
from hardware.exclusive import PortBusyError
from hardware.swap import SwappedPortsError
from orchestrator import __version__
from orchestrator.core.errors import LaunchError  # re-exported: commands catch it here
from orchestrator.core.exit_codes import ExitCode
from orchestrator.operator.inputs import OperatorInput
from orchestrator.operator.snapshot import SnapshotBox
from orchestrator.protocol.registry import PluginError
from orchestrator.recording.provenance import collect as collect_provenance
from orchestrator.recording.session import load_stored_q0
from orchestrator.run.orchestrator import Orchestrator, RunOutcome

EXIT_BAD_INPUT = ExitCode.BAD_INPUT
EMERGENCY_GIL_SLICE_S = 0.0005


@dataclass
class Prepared:
    """A session ready to run."""

    protocol: Any
    session: Any
    schedule: list[Any]
    participant: str
    seed: int | None
    start_index: int | None = None
    q0: int | None = None
    extra_manifest: dict[str, Any] = field(default_factory=dict)


def load_checked_protocol(path: str | Path, registry: Any = None) -> Any:
    """The validated protocol, or LaunchError with every problem, one per line; its kinds
    resolved from ``registry`` (the command's; left out: the installed plug-ins')."""
    from orchestrator.protocol import ProtocolError, load_protocol

    try:
        return load_protocol(path, registry)
    except ProtocolError as exc:
        lines = [f"{p.file}:{p.line}:{p.col}: {p.message}" for p in exc.problems]
        raise LaunchError("\n".join(lines) or str(exc)) from None
    except OSError as exc:
        raise LaunchError(f"{path}: cannot read the protocol: {exc.strerror or exc}") from None


def check_participant(participant: str) -> str:
    """A pseudonymous participant id, or LaunchError saying what is allowed."""
    from orchestrator.recording.session import PARTICIPANT_RE

    if not PARTICIPANT_RE.fullmatch(participant or ""):
        raise LaunchError(
            f"participant id {participant!r} refused: use a pseudonym of 1-32 letters, digits, "
            "'_' or '-' (no names, no spaces)"
        )
    return participant


def prepare_new(
    protocol_path: str | Path,
    participant: str,
    sessions_root: Path,
    clock: Clock,
    seed: int | None = None,
    mode: str = "run",
    info: Mapping[str, str] | None = None,
    controller_order: list[str] | None = None,
    elsewhere: str = "or choose another --sessions folder",
    rig: Any = None,
    cli: Mapping[str, Any] | None = None,
    registry: Any = None,
) -> Prepared:
    """Validate everything, then create the session and store what reproduces it.
    ``info``: the protocol's participant information as typed (a dry run makes up what is
    missing); ``controller_order``: a study's frozen controller order (``build_schedule``);
    ``elsewhere``: the way out a free-space refusal ends with; ``rig``: the rig profile
    (default: the one ``rigfile.locate`` chooses for ``mode``); ``cli``: the command line's
    values (``{"--hand": ...}``), the top layer; ``registry``: the command's (left out: the
    installed plug-ins')."""
    from orchestrator.protocol.schedule import build_schedule
    from orchestrator.recording.session import Session
    from orchestrator.spec.participant_info import InfoError, collect

    protocol = load_checked_protocol(protocol_path, registry)
    check_participant(participant)
    schedule = build_schedule(protocol, participant, seed_override=seed,
                              controller_order=controller_order)
    try:
        participant_info = collect(protocol.participant_info, info or {}, participant,
                                   simulate=mode == "dry-run")
    except InfoError as exc:
        raise LaunchError(f"{protocol.path}: {exc}") from None
    q0 = load_stored_q0(sessions_root, participant)
    from orchestrator.recording.session import q0_store_path
    from orchestrator.rigfile.layers import participant_values

    rig = rig if rig is not None else rig_for_mode(mode)
    lay = on_rig(protocol, rig, cli=cli, participant=participant_values(
        q0, q0_store_path(sessions_root, participant) if q0 is not None else None,
        participant_info))
    protocol = lay.protocol
    kind_of = protocol.kind_of  # each phase's kind, resolved when the protocol was built
    needs_q0 = [p.kind for p in schedule.trials if kind_of(p.phase_name).needs_q0]
    has_cal = any(kind_of(p.phase_name).provides_q0 for p in schedule.trials)
    if needs_q0 and not has_cal and q0 is None:
        raise LaunchError(
            f"{protocol.path}: the protocol's {needs_q0[0]} phase needs q0 but the protocol does "
            f"not calibrate it, and participant {participant} has no stored q0 "
            f"({sessions_root}/{participant}/q0.json); run protocols/calibrate_q0.yaml first or "
            "add a calibrate_q0 phase"
        )
    refuse_without_space(sessions_root, protocol, schedule.trials, elsewhere)
    Path(sessions_root).mkdir(parents=True, exist_ok=True)
    session = Session.create(Path(sessions_root), participant, protocol.name, protocol.path,
                             clock=clock)
    take_session_lock(session.path).record()  # one owner per session (session_lock)
    session.update_manifest(
        participant=participant,
        protocol_name=protocol.name,
        protocol_file=str(protocol.path),
        protocol_sha256=protocol.sha256,
        software_version=__version__,
        seed=schedule.seed,
        schedule=schedule.to_json(),
        q0=q0,
        mode=mode,
        completed_trials=[],
        resumes=[],
        status="created",
        provenance=collect_provenance(protocol),  # commit, kinds' and types' packages, OS
        participant_info=participant_info,
    )
    record_rig(session, lay)
    session.journal("machine", "session_created", protocol=protocol.name,
                    sha256=protocol.sha256, seed=schedule.seed, trials=len(schedule.trials),
                    mode=mode)
    return Prepared(protocol, session, list(schedule.trials), participant, schedule.seed, None, q0)


def prepare_resume(session_dir: Path, clock: Clock, mode: str,
                   cli: Mapping[str, Any] | None = None, registry: Any = None) -> Prepared:
    """Reopen an interrupted session at its first unfinished trial, schedule unchanged, on
    the session's copy of its rig profile (``rig.yaml``) with ``cli`` on top."""
    from orchestrator.protocol.schedule import Schedule
    from orchestrator.recording.session import Session

    session_dir = Path(session_dir)
    if not (session_dir / "manifest.json").is_file():
        raise LaunchError(f"{session_dir}: not a session folder (no manifest.json)")
    lock = take_session_lock(session_dir)  # a live owner: exit 2 before anything changes
    session = Session.open_existing(session_dir, clock=clock)
    m = session.manifest
    protocol = load_checked_protocol(session_dir / "protocol.yaml", registry)
    if protocol.sha256 != m.get("protocol_sha256"):
        raise LaunchError(f"{session_dir}/protocol.yaml: its SHA-256 no longer matches the "
                          "manifest; the session's protocol copy was changed", 1)
    protocol = session_rig(session_dir, protocol, cli).protocol  # the rig it was made on
    schedule = Schedule.from_json(m["schedule"])
    done = set(m.get("completed_trials", []))
    remaining = [p for p in schedule.trials if int(p.index) not in done]
    if not remaining:
        raise LaunchError(f"{session_dir}: every trial is already completed; nothing to resume", 0)
    refuse_without_space(session_dir, protocol, remaining,
                         "there (a session resumes in its own folder)")
    start = int(remaining[0].index)
    lock.record()  # from here on the session is this process's
    if lock.stale is not None:  # its owner died without its clean end
        session.journal("machine", "session_lock_taken_over", previous_owner=lock.stale)
    from orchestrator.recording.resume_state import previous_end

    status, reason = previous_end(session_dir, m)  # as found: manifest, guardian, or unknown
    resumes = list(m.get("resumes", []))
    resumes.append({"at_trial": start, "previous_status": status,
                    "previous_reason": reason, "mode": mode,
                    "provenance": collect_provenance(protocol)})  # the code may differ
    # until the run starts (``running``) the session stays aborted, so a resume that ends at
    # its checklist, however it ends, leaves a session the next resume reads right
    session.update_manifest(resumes=resumes, status="aborted", reason=reason)
    session.journal("operator", "resumed", at_trial=start, previous_status=status,
                    previous_reason=reason)
    return Prepared(protocol, session, list(schedule.trials), m["participant"], m.get("seed"),
                    start, m.get("q0"))


def rig_for_mode(mode: str) -> Any:
    """The rig profile ``rigfile.locate`` chooses when none is given: a run looks in the
    default locations, a dry run takes the shipped simulated rig."""
    from orchestrator.rigfile.locate import rig_for

    return rig_for(None, real=mode == "run")


def on_rig(protocol: Any, rig: Any, cli: Mapping[str, Any] | None = None,
           participant: Mapping[str, Any] | None = None) -> Any:
    """The protocol's effective values on ``rig`` (``rigfile.layers.Layered``), or
    LaunchError (exit 2) with every problem when the rig cannot run it (a looser safety bound,
    a phase its sensor cannot serve): before any folder is made or port opened."""
    from orchestrator.rigfile.capability import rig_problems_for
    from orchestrator.rigfile.layers import layered

    if rig is not None:
        problems = rig_problems_for(protocol, rig)
        if problems:
            raise LaunchError("\n".join(str(p) for p in problems))
    return layered(protocol, rig, cli=cli, participant=participant)


def effective_protocol(path: str | Path, rig: Any, cli: Mapping[str, Any] | None = None) -> Any:
    """The checked protocol with the rig's and the command line's values applied."""
    return on_rig(load_checked_protocol(path), rig, cli).protocol


def record_rig(session: Any, lay: Any) -> None:
    """Keep the rig profile beside the protocol (``rig.yaml``, for resume), name it in the
    manifest with every effective value's layer and source, and report a protocol that
    overrides the rig (stderr and the journal)."""
    from orchestrator.recording.storage import atomic_write_text

    rig = lay.rig
    if rig is not None:
        atomic_write_text(session.path / "rig.yaml", rig.text, prefix=".rig-")
    session.update_manifest(
        rig=None if rig is None else {"name": rig.name, "file": rig.shown,
                                      "sha256": rig.sha256},
        effective=lay.effective_json())
    note = lay.override_note()
    if note:
        print(note, file=sys.stderr, flush=True)
        session.journal("machine", "protocol_overrides_rig", keys=list(lay.overrides),
                        rig=rig.shown if rig is not None else None)


def session_rig(session_dir: Path, protocol: Any, cli: Mapping[str, Any] | None) -> Any:
    """The layers of a resumed session: its own copy of the rig profile (none for a session
    made before rig profiles: the protocol alone), with the command line on top."""
    from orchestrator.rigfile import RigError, load_rig

    copy = Path(session_dir) / "rig.yaml"
    if not copy.is_file():
        return on_rig(protocol, None, cli)
    try:
        rig = load_rig(copy)
    except RigError as exc:
        raise LaunchError("\n".join(str(p) for p in exc.problems)) from None
    return on_rig(protocol, rig, cli)


def take_session_lock(folder: Path) -> Any:
    """This process's hold on the session, or LaunchError (exit 2) naming the live owner."""
    from orchestrator.recording.session_lock import SessionBusyError, SessionLock

    try:
        return SessionLock.take(folder)
    except SessionBusyError as exc:
        raise LaunchError(str(exc)) from None


def refuse_without_space(sessions_root: str | Path, protocol: Any, trials: Any,
                         elsewhere: str = "or choose another --sessions folder") -> None:
    """LaunchError (exit 2) when the disk holds less than twice what ``trials`` may write;
    called before any port opens (``storage.space_problem`` has the estimate)."""
    from orchestrator.recording.storage import space_problem

    problem = space_problem(sessions_root, protocol, trials, elsewhere)
    if problem is not None:
        raise LaunchError(f"not started: {problem}")


@contextmanager
def signals_to_emergency(inputs: OperatorInput) -> Iterator[None]:
    """Ctrl-C, SIGTERM, SIGHUP and every other signal that would end or stop the process
    take the emergency path (open the hand first) or are ignored: the table and the reasons
    are in ``orchestrator.operator.signals``."""
    from orchestrator.operator import signals

    with signals.signals_to_emergency(inputs.emergency):
        yield


@contextmanager
def short_gil_slices(seconds: float = EMERGENCY_GIL_SLICE_S) -> Iterator[None]:
    """A thread that wakes (the key reader on ``x``) waits for the running one to give up
    the interpreter lock for up to the switch interval, 5 ms by default: shorten it for the
    length of a run so the emergency path is not queued behind the loop or a stuck display."""
    old = sys.getswitchinterval()
    sys.setswitchinterval(min(old, seconds))
    try:
        yield
    finally:
        sys.setswitchinterval(old)


def execute(
    prepared: Prepared,
    *,
    clock: Clock,
    hand: Any,
    board: Any,
    sessions_root: Path,
    inputs: OperatorInput | None = None,
    box: SnapshotBox | None = None,
    agent: Any = None,
    hardware_identity: dict[str, Any] | None = None,
    around: Callable[[Orchestrator], Any] | None = None,
    before_activate: Callable[[], Any] | None = None,
) -> RunOutcome:
    """Connect the devices (refusing to start if one does not answer), let ``before_activate``
    run (the pre-run checklist), activate the hand, run, and always leave a closed session."""
    inputs = inputs or OperatorInput()
    session = prepared.session
    guardian = None
    try:
        hand.connect()
        if prepared.start_index is not None:  # a resume: the hand may still be closed
            from orchestrator.recording.resume_state import release_before_checklist

            release_before_checklist(hand, clock, session)
        board.connect()
        _check_device_limits(prepared, hand, board)
        if before_activate is not None:
            try:
                before_activate()
            except BaseException:
                _close_quietly(hand, board)
                raise
        guardian = _start_guardian(prepared, hand, board, clock, inputs)  # before the motor
        hand.activate()
    except PluginError as exc:  # the hand kind's own code (guardian_open): nothing moved
        _close_quietly(guardian, hand, board)
        refuse_unopened(session, exc)
    except DeviceError as exc:
        session.journal("safety", "device_not_ready", device=exc.device, port=exc.port,
                        error=str(exc))
        session.update_manifest(status="aborted", reason=f"device not ready: {exc}")
        _close_quietly(guardian, hand, board)
        from orchestrator.recording.storage import discard_unstarted

        discard_unstarted(session)  # nothing was recorded: leave no empty session behind
        code = EXIT_BAD_INPUT if isinstance(exc, UnsupportedDeviceError | SwappedPortsError
                                            | PortBusyError) else 1
        hint = (f"; try --hand {board.port} --sensors {hand.port}"
                if isinstance(exc, SwappedPortsError) and exc.port == hand.port else "")
        raise LaunchError(f"not started: {exc}{hint}", code) from None
    identity = dict(hardware_identity or {})
    identity.setdefault("hand", _identity(hand))
    identity.setdefault("sensors", _identity(board))
    identity["hand_limits"] = [hand.limits.q_min, hand.limits.q_max]
    if getattr(hand, "details", None):
        identity["hand_device"] = hand.details  # firmware version and device type
    session.update_manifest(hardware=identity, started_utc=session.manifest.get("started_utc"))
    try:
        orch = Orchestrator(
            protocol=prepared.protocol, session=session, schedule=prepared.schedule,
            clock=clock, hand=hand, board=board, inputs=inputs,
            participant=prepared.participant, sessions_root=sessions_root, q0=prepared.q0,
            box=box, agent=agent, start_index=prepared.start_index,
        )
        ctx = around(orch) if around is not None else None
        orch.guardian = guardian
    except Exception as exc:  # the hand is on: open it before anything is said
        _release_unstarted(session, hand, board, clock, exc, guardian)
    try:
        with signals_to_emergency(inputs), short_gil_slices():
            if ctx is not None:
                with ctx:
                    return orch.run()
            return orch.run()
    finally:
        _close_quietly(guardian, hand, board)
        from orchestrator.recording.session_lock import release_held

        release_held(session.path)  # a clean end: the next process may take the session


def _identity(device: Any) -> str:
    """What the manifest calls a device: its own identity (the SoftHand's serial number),
    else its device name on its port (``strain2 board on /dev/ttyACM0``)."""
    own = getattr(device, "identity", None)
    if isinstance(own, str) and own:
        return own
    name = getattr(device, "device", None)
    return f"{name} on {device.port}" if name else str(device.port)


def refuse_unopened(session: Any, exc: Exception) -> NoReturn:
    """A device kind's own code failed before any device was connected (its ``open``, its
    ``channels``, its emulator: ``devices.hooks``): record why, keep no session folder when
    nothing was recorded, and end with the plug-in's one line (exit 2)."""
    from orchestrator.recording.storage import discard_unstarted

    try:
        session.journal("safety", "device_not_ready", error=str(exc))
        session.update_manifest(status="aborted", reason=f"device not ready: {exc}")
    except OSError:
        pass
    kept = ("no session folder was kept" if discard_unstarted(session)
            else f"the session folder is kept: {session.path}")
    raise LaunchError(f"not started: {exc}; the hand was not activated; {kept}",
                      EXIT_BAD_INPUT) from None


def _release_unstarted(session: Any, hand: Any, board: Any, clock: Clock,
                       exc: Exception, guardian: Any = None) -> NoReturn:
    """The hand was activated but the run could not be set up: open it, record why, and end
    with one line (a plug-in's own failure names its package; exit 2 as for bad input)."""
    from orchestrator.control.release import open_and_release

    why = str(exc) if isinstance(exc, PluginError) else f"{type(exc).__name__}: {exc}"
    opened = open_and_release(hand, clock, session.journal)
    session.journal("safety", "setup_failed", error=why, hand_opened=opened)
    session.update_manifest(status="aborted", reason=f"could not set up the run: {why}",
                            hand_opened=opened)
    _close_quietly(guardian, hand, board)
    raise LaunchError(f"run aborted before its first trial (the hand was opened): {why}",
                      EXIT_BAD_INPUT if isinstance(exc, PluginError) else 1) from None


def _check_device_limits(prepared: Prepared, hand: Any, board: Any) -> None:
    """The protocol's current trip must not exceed the hand's own current limit (read at
    connect): the device would cut the motor before the envelope saw anything."""
    limit = getattr(hand.limits, "current_ma", None)
    trip = prepared.protocol.safety.current_trip_ma
    if limit is not None and limit > 0 and trip > limit:
        _close_quietly(hand, board)
        prepared.session.update_manifest(status="aborted", reason="current trip above the "
                                         "device's current limit")
        from orchestrator.recording.storage import discard_unstarted

        discard_unstarted(prepared.session)  # nothing was recorded: leave no folder behind
        raise LaunchError(
            f"{prepared.protocol.path}: safety.current_trip_ma {trip:g} mA is above the hand's "
            f"own current limit of {limit} mA (device parameter 13); allowed: at most {limit}")


def _start_guardian(prepared: Prepared, hand: Any, board: Any, clock: Clock,
                    inputs: OperatorInput) -> Any:
    """The guardian process (orchestrator.control.guardian_link), before the hand is
    activated; a guardian that cannot start refuses the run (exit 1), nothing moved."""
    from orchestrator.control.guardian_link import GuardianError, start_for
    from orchestrator.devices.chosen import guardian_open, rig_devices

    try:
        return start_for(hand, prepared.session, prepared.protocol.safety, clock,
                         lambda why, _event: inputs.emergency(why, "safety"),
                         guardian_open(rig_devices(prepared.protocol)))
    except GuardianError as exc:
        _close_quietly(hand, board)
        prepared.session.update_manifest(status="aborted", reason=str(exc))
        from orchestrator.recording.storage import discard_unstarted

        discard_unstarted(prepared.session)
        raise LaunchError(f"not started: {exc}; the hand was not activated", 1) from None


def _close_quietly(*devices: Any) -> None:
    for dev in devices:
        if dev is None:
            continue
        try:
            dev.close()
        except Exception:  # closing after a fault must not hide the fault
            pass


def unique_rig_name() -> str:
    """A fresh name for an in-process simulated rig."""
    return f"dry-{uuid.uuid4().hex[:8]}"


def report(outcome: RunOutcome) -> None:
    """Tell the operator how the run ended and where the data is (the path is the last line).
    Where the terminal went away, the words go nowhere; the session holds them."""
    from orchestrator.operator.terminal_watch import silence_lost_outputs

    silence_lost_outputs()
    try:
        _report(outcome)
    except OSError:  # a terminal that hung up since: nothing left to tell
        silence_lost_outputs()


def _report(outcome: RunOutcome) -> None:
    if outcome.status != "completed":
        print(f"run {outcome.status}: {outcome.reason}", file=sys.stderr)
        if outcome.every_trial_done:  # only the record's end failed: nothing to redo
            print("every trial was recorded; there is nothing to resume", file=sys.stderr)
        else:
            print(f"every file recorded so far is kept; continue with: handshake resume "
                  f"{outcome.session_path}", file=sys.stderr)
    print(outcome.session_path, flush=True)
