"""The simulated rig for dry runs: a simulated participant's world behind emulated ports, the
production drivers in front of them, and the simulated operator.

Used by ``handshake dry-run`` and ``handshake resume --dry-run``.
"""

from __future__ import annotations

import sys
import urllib.parse
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hardware.base import Clock
from orchestrator.control.clock import MonotonicClock, VirtualClock
from orchestrator.operator.inputs import OperatorInput
from orchestrator.operator.snapshot import SnapshotBox
from orchestrator.run.launch import Prepared, execute, unique_rig_name
from orchestrator.run.orchestrator import RunOutcome
from orchestrator.run.realtime_request import RealtimePlan, wrap_around
from orchestrator.simulation.operator import SimulatedOperator


@dataclass
class SimRigParts:
    """Everything a dry run plugs together."""

    name: str
    world: Any
    participant: Any
    hand: Any
    board: Any


def clock_for(realtime: bool) -> Clock:
    """The wall clock for ``--realtime``, else a virtual clock."""
    return MonotonicClock() if realtime else VirtualClock()


def simulated_answers(protocol_path: str | Path, participant: str, seed: int | None,
                      info: Mapping[str, str], registry: Any = None) -> dict[str, str]:
    """``info`` plus the simulated participant's own answer to each field a phase asks of
    them (``InfoField.simulated_by``, e.g. their hand size), so a dry run uses the same person
    the world simulates (drawn from the id and ``seed``, as ``build_sim_rig`` does)."""
    from orchestrator.run.launch import load_checked_protocol
    from orchestrator.simulation import population

    fields = [f for f in load_checked_protocol(protocol_path, registry).participant_info
              if f.simulated_by is not None and f.id not in info]
    if not fields:
        return dict(info)
    profile = population.draw(participant, seed or 0)
    return {**info, **{f.id: str(getattr(profile, str(f.simulated_by))) for f in fields}}


def build_sim_rig(prepared: Prepared, clock: Clock, seed: int | None = None,
                  wiretap: str | None = None) -> SimRigParts:
    """Register a simulated world and open the production drivers on its emulated ports.

    ``wiretap`` (a file path) records every frame the emulated hand receives, time-stamped
    (``qbsim://...&wiretap=``), for measuring press-to-wire latencies."""
    from orchestrator.protocol.registry import PluginError
    from orchestrator.run.launch import refuse_unopened

    try:
        return _build(prepared, clock, seed, wiretap)
    except PluginError as exc:  # a device kind's own code failed: one line, no empty folder
        refuse_unopened(prepared.session, exc)


def _build(prepared: Prepared, clock: Clock, seed: int | None, wiretap: str | None
           ) -> SimRigParts:
    from hardware.sim.world import SimWorld
    from orchestrator.devices import HAND_WHAT, SENSOR_WHAT, device_registry
    from orchestrator.devices.chosen import open_rig_devices, rig_devices, sensor_channels
    from orchestrator.devices.hooks import kind_call
    from orchestrator.simulation import population
    from orchestrator.simulation.participant import SimulatedParticipant

    protocol = prepared.protocol
    d = rig_devices(protocol)
    reg = device_registry()
    hand_kind, sensor_kind = reg.hand(d.hand_kind), reg.sensor(d.sensor_kind)
    kind_call(HAND_WHAT, d.hand_kind, "emulator.register()", hand_kind.emulator.register)
    kind_call(SENSOR_WHAT, d.sensor_kind, "emulator.register()", sensor_kind.emulator.register)
    # The simulated person depends on the id and --seed only, so the same participant has the
    # same hand in every protocol and on resume.
    if seed is None:
        seed = int(prepared.session.manifest.get("sim_seed") or 0)
    prepared.session.update_manifest(sim_seed=seed)
    profile = population.draw(prepared.participant, seed)
    participant = SimulatedParticipant(profile)
    # the world's FSR counts (a sensor reporting newtons samples its true force instead)
    channels = (sensor_channels(d.sensor_kind, d.sensor_settings)
                if sensor_kind.reports == "counts" else 3)
    world = SimWorld(clock, participant, channels=max(3, channels))
    name = unique_rig_name()
    world.register(name)
    hand_url = kind_call(HAND_WHAT, d.hand_kind, "emulator.sim_url()",
                         hand_kind.emulator.sim_url, name, d.hand_settings)
    if wiretap:
        hand_url += ("&" if "?" in hand_url else "?") + "wiretap=" + urllib.parse.quote(
            str(wiretap), safe="")
    hand, board = open_rig_devices(d.hand_kind, hand_url, d.hand_settings, d.sensor_kind,
                                   kind_call(SENSOR_WHAT, d.sensor_kind,
                                             "emulator.sim_url()", sensor_kind.emulator.sim_url,
                                             name, d.sensor_settings),
                                   d.sensor_settings, clock)
    return SimRigParts(name, world, participant, hand, board)


@dataclass(frozen=True)
class SimRunOptions:
    """How a simulated run is shown and driven: ``realtime`` (wall-clock pace, the live
    panel), who presses the keys (``operator``: None for the simulated operator, or
    ``"keyboard"``), ``quiet`` (no progress bar), where sessions go (None: above the
    session's folder) and the real-time plan (``preflight.check_host``'s)."""

    realtime: bool = False
    operator: str | None = None
    quiet: bool = False
    sessions: Path | None = None
    realtime_plan: RealtimePlan | None = None


def run_prepared(prepared: Prepared, rig: SimRigParts, clock: Clock,
                 options: SimRunOptions, agent: Any = None, lab: Any = None,
                 late: Any = None) -> RunOutcome:
    """Run on the simulated rig, with the live panel and keyboard when asked for; ``agent``
    replaces the simulated operator (scripts and tests that press keys of their own); ``lab``
    taps the run for the LSL streams (``orchestrator.lab.options.lab_streams``); ``late``
    asks the checklist items that follow a phase (``operator.late_checklist``)."""
    from hardware.sim import registry
    from orchestrator.lab.options import compose
    from orchestrator.operator.late_checklist import Agents, GatedBox, GatedInput

    inputs = GatedInput(late) if late is not None else OperatorInput()
    realtime = options.realtime
    keyboard = options.operator == "keyboard"
    interactive = realtime and sys.stdin.isatty()
    if agent is None:
        agent = _ParticipantOnly(rig.participant) if keyboard else (
            SimulatedOperator(rig.participant))
    if late is not None:
        agent = Agents(late, agent)
    box = (GatedBox(late) if late is not None else SnapshotBox()) if realtime else None
    identity = {"hand": f"emulated {rig.hand.device} ({rig.name})",
                "sensors": f"emulated {rig.board.device} ({rig.name})",
                "participant_profile": _profile_dict(rig.participant)}

    def around(orch: Any) -> Any:
        return _operator_terminal(inputs, box, interactive, realtime, orch,
                                  quiet=options.quiet)

    try:
        return execute(prepared, clock=clock, hand=rig.hand, board=rig.board,
                       sessions_root=options.sessions if options.sessions is not None else
                       prepared.session.path.parent.parent,
                       inputs=inputs, box=box, agent=agent, hardware_identity=identity,
                       around=wrap_around(options.realtime_plan, compose(around, lab)))
    finally:
        registry.unregister(rig.name)


class _ParticipantOnly:
    """With a human operator in a dry run, the participant still needs its task updates."""

    def __init__(self, participant: Any) -> None:
        self.participant = participant

    def on_state(self, orch: Any, sub: str, plan: Any) -> None:
        t = orch.clock.now()
        if sub == "running":
            from orchestrator.simulation.operator import start_participant_task

            start_participant_task(self.participant, orch, plan, t)
        else:
            self.participant.set_task("idle", t)

    def on_tick(self, orch: Any, rec: Any) -> None:
        return None


def _profile_dict(participant: Any) -> dict[str, Any]:
    profile = getattr(participant, "profile", None)
    if profile is None:
        return {}
    try:
        from dataclasses import asdict

        return {k: v for k, v in asdict(profile).items() if isinstance(v, int | float | str)}
    except TypeError:
        return {}


@contextmanager
def _operator_terminal(inputs: OperatorInput, box: SnapshotBox | None, interactive: bool,
                       realtime: bool, orch: Any, quiet: bool) -> Iterator[None]:
    """The live panel and keys for ``--realtime``; a progress bar for fast runs."""
    from orchestrator.run.rig import operator_terminal

    if realtime and box is not None and not (quiet and not _stdout_is_terminal()):
        # --quiet without a terminal: no status line each second (the panel's plain form)
        with operator_terminal(inputs, box, keys=interactive, protocol=orch.protocol):
            yield
        return
    from contextlib import ExitStack

    with ExitStack() as stack:
        if _stdin_is_terminal():  # x stops a fast run too; the simulated operator does the rest
            from orchestrator.operator.keys import KeyReader

            stack.enter_context(KeyReader(inputs, stream=sys.stdin, keymap={},
                                          prompt_keymap={}))
        if not quiet:
            from orchestrator.operator.progress import TrialProgress

            stack.enter_context(TrialProgress(orch))
        yield


def _stdout_is_terminal() -> bool:
    try:
        return sys.stdout.isatty()
    except (AttributeError, ValueError):
        return False


def _stdin_is_terminal() -> bool:
    try:
        return sys.stdin.isatty()
    except (AttributeError, ValueError):
        return False
