"""A dry run with faults: the simulated rig of ``handshake dry-run`` (simulated participant,
emulated devices, production drivers, simulated operator) with every port behind
``fault://`` so a test can pull a cable, mute a device or flip bits at a chosen moment.

The session folder it writes is an ordinary dry-run session: ``handshake resume`` continues it.
"""

from __future__ import annotations

import csv
import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hardware.fsr.driver import FsrBoard
from hardware.qb import codec
from hardware.qb.driver import SoftHand
from hardware.sim import faults, registry
from hardware.sim.world import SimWorld
from orchestrator.control.clock import VirtualClock
from orchestrator.core.seeds import sim_participant_seed
from orchestrator.operator.inputs import OperatorInput
from orchestrator.run.launch import execute, prepare_new, unique_rig_name
from orchestrator.simulation import population
from orchestrator.simulation.operator import SimulatedOperator
from orchestrator.simulation.participant import SimulatedParticipant

STEP = """\
name: fault_step
hardware:
  hand: {url: "qbsim://rig"}
  sensors: {url: "fsrsim://rig", rate_hz: 100}
phases:
  - {kind: step, levels: [8000, 15000], hold_s: 1.0, repeats: 3, rest_s: 0.3}
"""
OPEN_FRAME = codec.set_inputs(0, 0, 1)


@dataclass
class FaultAt:
    """Do ``action(rig)`` once trial ``trial`` has been running ``after_s`` seconds."""

    trial: int
    after_s: float
    action: Callable[[FaultRig], None]
    t: float | None = None  # when it fired, on the run's clock
    perf: float | None = None  # when it fired, time.perf_counter()


class FaultOperator(SimulatedOperator):
    """The dry run's operator, plus the fault schedule; with ``hold=True`` it does not confirm
    a suspension until the test sets ``hold = False`` (a person who has not looked yet)."""

    def __init__(self, participant: Any, rig: FaultRig, at: list[FaultAt],
                 hold: bool = False) -> None:
        super().__init__(participant)
        self.rig = rig
        self.at = at
        self.hold = hold
        self.states: list[tuple[float, str]] = []
        self.each_tick: Callable[[Any, Any], None] | None = None

    def on_state(self, orch: Any, sub: str, plan: Any) -> None:
        self.states.append((orch.clock.now(), sub))
        super().on_state(orch, sub, plan)

    def on_tick(self, orch: Any, rec: Any) -> None:
        t = rec.inputs.t
        for f in self.at:
            if f.t is None and orch.handler is not None and orch.plan.index == f.trial and (
                orch.sub_state == "running" and t - orch.handler.t_start >= f.after_s
            ):
                f.t, f.perf = t, time.perf_counter()
                f.action(self.rig)
        if self.each_tick is not None:
            self.each_tick(orch, rec)
        if self.hold and self._sub == "suspended":
            return
        super().on_tick(orch, rec)


@dataclass
class FaultRig:
    """The parts of one faulty dry run."""

    name: str
    clock: VirtualClock
    world: Any
    hand_plan: faults.FaultPlan
    board_plan: faults.FaultPlan
    hand: SoftHand
    board: FsrBoard
    rig: registry.SimRig
    outcome: Any = None
    error: BaseException | None = None
    session: Path | None = None
    operator: FaultOperator | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def opens_after(self, perf: float) -> list[faults.TapEntry]:
        """Open commands (SET_INPUTS 0) written to the hand's wire after ``perf``."""
        return [e for e in self.hand_plan.tap if e.perf_s >= perf and e.data == OPEN_FRAME]


def run_faulty(tmp_path: Path, at: list[FaultAt], *, protocol: str = STEP,
               participant: str = "F01", hold: bool = False,
               physics: Callable[[FaultRig], None] | None = None,
               each_tick: Callable[[FaultRig, Any, Any], None] | None = None) -> FaultRig:
    """Run ``protocol`` as a dry run with the faults ``at``; the rig keeps the outcome (or
    the exception ``execute`` re-raised)."""
    path = tmp_path / "protocol.yaml"
    path.write_text(protocol)
    sessions = tmp_path / "sessions"
    clock = VirtualClock()
    prepared = prepare_new(path, participant, sessions, clock, mode="dry-run")
    prepared.session.update_manifest(sim_seed=0)
    profile = population.draw(participant, sim_participant_seed(participant, 0))
    person = SimulatedParticipant(profile)
    world = SimWorld(clock, person, channels=3)
    name = unique_rig_name()
    world.register(name)
    rig_entry = registry.lookup(name)
    hand_plan = faults.FaultPlan(f"qbsim://{name}?id=1", clock)
    board_plan = faults.FaultPlan(f"fsrsim://{name}?rate=100", clock)
    hand = SoftHand(faults.register(f"{name}-hand", hand_plan), clock=clock, timeout_s=0.05,
                    retries=2)
    board = FsrBoard(faults.register(f"{name}-board", board_plan), clock=clock, rate_hz=100)
    rig = FaultRig(name, clock, world, hand_plan, board_plan, hand, board, rig_entry)
    if physics is not None:
        physics(rig)
    rig.operator = FaultOperator(person, rig, at, hold=hold)
    if each_tick is not None:
        rig.operator.each_tick = lambda orch, rec: each_tick(rig, orch, rec)
    try:
        rig.outcome = execute(prepared, clock=clock, hand=hand, board=board,
                              sessions_root=sessions, inputs=OperatorInput(),
                              agent=rig.operator,
                              hardware_identity={"hand": "faulty emulated SoftHand",
                                                 "sensors": "faulty emulated FSR board"})
    except Exception as exc:  # noqa: BLE001 - the test looks at it
        rig.error = exc
    finally:
        registry.unregister(name)
        faults.unregister(f"{name}-hand")
        faults.unregister(f"{name}-board")
    rig.session = Path(prepared.session.path)
    return rig


# -- what every fault test checks afterwards ---------------------------------------------------
def manifest(session: Path) -> dict:
    return json.loads((session / "manifest.json").read_text())


def journal(session: Path) -> list[dict]:
    return [json.loads(line) for line in (session / "journal.jsonl").read_text().splitlines()]


def events(session: Path, name: str) -> list[dict]:
    return [e for e in journal(session) if e["event"] == name]


def csv_rows(path: Path, torn_ok: bool = False) -> list[dict[str, str]]:
    """Rows of a trial CSV; every row has the header's width (a torn last line only when
    ``torn_ok``: after a SIGKILL)."""
    text = path.read_text()
    lines = text.split("\n")
    if lines[-1] != "":
        assert torn_ok, f"{path.name}: last row torn"
        lines = lines[:-1]
    else:
        lines = lines[:-1]
    rows = list(csv.reader(lines))
    width = len(rows[0])
    assert all(len(r) == width for r in rows), f"{path.name}: a damaged row"
    return [dict(zip(rows[0], r, strict=True)) for r in rows[1:]]


def check_files_parse(session: Path, torn_ok: bool = False) -> dict[str, list[dict]]:
    """manifest, journal, responses and every trial CSV parse; returns the CSV rows by name."""
    manifest(session)
    journal(session)
    for answers in sorted(session.glob("responses*.csv")):
        csv_rows(answers)
    return {p.name: csv_rows(p, torn_ok) for p in sorted(session.glob("[0-9][0-9]-*.csv"))}


def check_contiguous(rows: list[dict], rate_hz: float, until_t: float,
                     real: bool = False) -> None:
    """One row per tick from the first to ``until_t``: no sample before the fault is missing.
    On a virtual clock ticks are exactly one period apart; on a real one (``real``) a loaded
    host may start a tick late or skip a deadline, so only order and a bound on gaps hold."""
    t = [float(r["t"]) for r in rows]
    assert t, "no rows"
    steps = [b - a for a, b in zip(t, t[1:], strict=False)]
    if real:
        # a stall on a loaded host skips deadlines (no tick, so no row): bound it loosely
        assert all(0 < s < 0.5 for s in steps), f"a gap of {max(steps):.3f} s"
    else:
        assert all(abs(s - 1 / rate_hz) < 1e-6 for s in steps), "a tick is missing"
    assert t[-1] >= until_t - 1 / rate_hz - 1e-9, f"rows end at {t[-1]}, fault at {until_t}"


def run_clock_t(session: Path, wall: float) -> float:
    """``wall`` (time.time()) on the run's clock, from the journal's own t/utc pairs."""
    from datetime import datetime

    last = journal(session)[-1]
    utc = datetime.fromisoformat(last["utc"].replace("Z", "+00:00")).timestamp()
    return wall - (utc - last["t"])


def digests(session: Path) -> dict[str, str]:
    """SHA-256 of every trial CSV (a resume must leave completed trials untouched)."""
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in session.glob("[0-9][0-9]-*.csv")}


def resume_completes(session: Path, interrupted: int) -> dict:
    """``handshake resume SESSION``: same frozen schedule, completed trials untouched, the
    interrupted trial redone (its partial file kept aside), the session completed."""
    import contextlib
    import io

    from orchestrator.cli import main as handshake

    before = manifest(session)
    files = digests(session)
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = handshake(["resume", str(session), "--quiet"])
    after = manifest(session)
    assert code == 0, after.get("reason")
    assert after["status"] == "completed"
    assert after["schedule"] == before["schedule"]
    assert after["resumes"][-1]["at_trial"] == interrupted
    now = digests(session)
    for name, digest in files.items():
        index = int(name[:2])
        if index in before["completed_trials"]:
            assert now[name] == digest, f"{name} changed on resume"
        elif index == interrupted and "interrupted" not in name:
            aside = name.replace(".csv", "-interrupted-1.csv")
            assert now.get(aside) == digest, f"{name} was not kept aside"
    every = [t["index"] for t in after["schedule"]["trials"]]
    assert sorted(after["completed_trials"]) == every
    return after
