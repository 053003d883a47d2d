"""Dry-run speed: a whole user-study dry run for one participant on the virtual clock.

Prints, all measured in the same run:

- simulated seconds per wall second of the dry run (target: >= 500x real time), its CPU time,
  and the setup before the first tick;
- the same figure for the bare control loop over the same emulated devices with no session
  files and no state machine -- the ceiling the drivers and emulators allow;
- one 10 ms tick broken into its parts, each timed alone (codecs, motor, world, both drivers
  over the emulated ports, the loop's own logic, a trial row), and three of them run together,
  which costs more than their sum: in a tick each part runs with the rest of the tick's code
  and data around it;
- the Python and builtin calls a bare-loop tick makes (a count: load on the machine cannot
  move it) and what an empty call costs here.

    python bench/dryrun.py [--protocol protocols/user_study.yaml] [--participants N]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from hardware import urls
from orchestrator.cli import main as handshake

ROOT = Path(__file__).resolve().parents[1]
TARGET = 500.0
TICK_S = 0.01  # the protocol's 100 Hz


def dry_run(protocol: Path, participant: str, root: Path) -> tuple[float, float, float, float]:
    """(simulated seconds, wall seconds, CPU seconds, wall seconds before the first tick) of
    one dry run."""
    from orchestrator.control.loop import ControlLoop

    started: list[float] = []
    run = ControlLoop.run

    def timed_run(self, **kwargs):  # note when the loop starts: the rest is setup
        started.append(time.perf_counter())
        return run(self, **kwargs)

    ControlLoop.run = timed_run
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        code = handshake(["dry-run", str(protocol), "--participant", participant,
                          "--sessions", str(root), "--quiet"])
    finally:
        ControlLoop.run = run
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    if code != 0:
        raise SystemExit(f"dry run exited with {code}")
    session = next((root / participant).glob("*-*"))
    last = json.loads((session / "journal.jsonl").read_text().splitlines()[-1])
    return float(last["t"]), wall, cpu, (started[0] - t0 if started else 0.0)


def _rig(name: str):
    """A registered simulated world on a virtual clock, the participant shaking hands."""
    from hardware.sim.world import SimWorld
    from orchestrator.control.clock import VirtualClock
    from orchestrator.simulation import population
    from orchestrator.simulation.participant import SimulatedParticipant

    clock = VirtualClock()
    participant = SimulatedParticipant(population.draw("bench", 1))
    world = SimWorld(clock, participant)
    world.register(name)
    # handshakes without end (a user-study trial stops after its planned ones): hand in, out
    participant.set_task("handshakes", 0.0, controller="C4")
    return clock, participant, world


def _bare_loop(name: str):
    """The control loop alone (C4 in a handshake trial) over a fresh emulated rig."""
    from hardware.fsr.driver import FsrBoard
    from hardware.qb.driver import SoftHand
    from orchestrator.control.controllers import PRESETS
    from orchestrator.control.delay import DelayLine
    from orchestrator.control.force_map import ForceMap
    from orchestrator.control.loop import ControlLoop
    from orchestrator.control.modes import ControllerMode
    from orchestrator.control.safety import SafetyEnvelope, SafetyLimits
    from orchestrator.control.sensor_chain import SensorChain

    clock, participant, _world = _rig(name)
    hand = SoftHand(f"qbsim://{name}", clock=clock)
    board = FsrBoard(f"fsrsim://{name}?rate=100", clock=clock)
    hand.connect()
    board.connect()
    hand.activate()
    envelope = SafetyEnvelope(SafetyLimits(), hand.limits)
    fmap = ForceMap()
    envelope.set_participant(participant.profile.q0, fmap)
    loop = ControlLoop(clock=clock, rate_hz=100, hand=hand, board=board, chain=SensorChain(),
                       delay=DelayLine(0.12), envelope=envelope,
                       mode=ControllerMode(PRESETS["C4"], fmap, participant.profile.q0))
    return clock, loop


def bare_loop(seconds: float) -> tuple[float, float]:
    """(simulated, wall) seconds of the control loop alone over the same emulated rig."""
    clock, loop = _bare_loop("bench")
    t_sim0 = clock.now()
    t0 = time.perf_counter()
    loop.run(max_ticks=int(seconds * 100))
    wall = time.perf_counter() - t0
    return clock.now() - t_sim0, wall


def calls_per_tick(ticks: int = 500) -> tuple[float, float]:
    """(Python-level calls, builtin calls) per bare-loop tick: a count, so load cannot move it."""
    _clock, loop = _bare_loop("bench-calls")
    counts = {"call": 0, "c_call": 0}

    def profile(frame, event, arg) -> None:
        if event in counts:
            counts[event] += 1

    sys.setprofile(profile)
    try:
        loop.run(max_ticks=ticks)
    finally:
        sys.setprofile(None)
    return counts["call"] / ticks, counts["c_call"] / ticks


def empty_call_s(n: int = 200_000) -> float:
    """Seconds per call of a method that does nothing: what one Python call costs here."""

    class Thing:
        def nothing(self, x: int) -> int:
            return x

    thing = Thing()
    return _per_call(thing.nothing, n)


# -- the parts of one tick, each alone ---------------------------------------------------------


def _per_call(fn: Callable[[int], None], n: int) -> float:
    """Seconds per call of ``fn(k)``, the best of three runs of ``n`` calls (load spikes)."""
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for k in range(n):
            fn(k)
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def _levels(k: int) -> int:
    """A moving reference: a new closure every 20 ticks, as a controller in a handshake."""
    return 9000 + (k // 20 % 13) * 500


def part_qb_codec() -> Callable[[int], None]:
    """The SoftHand's bytes of one tick, codec only: SET_INPUTS and GET_CURR_AND_MEAS encoded,
    parsed device side, the 15-byte reply encoded and parsed host side."""
    from hardware.qb import codec

    host, device = codec.FrameDecoder(), codec.FrameDecoder(device_side=True)
    ask = codec.get_curr_and_meas(1)

    def tick(k: int) -> None:
        (req,) = device.feed(codec.set_inputs(_levels(k), 0, 1))
        codec.parse_int16_request(req, 2)
        device.feed(ask)
        answer = codec.reply_int16(codec.CMD_GET_CURR_AND_MEAS, (120, 0, 9500, 0, 0), 1)
        host.feed(answer[:4])
        (f,) = host.feed(answer[4:])
        codec.decode_curr_and_meas(f)

    return tick


def part_fsr_codec() -> Callable[[int], None]:
    """One sample frame encoded by the board and decoded by the host."""
    from hardware.fsr import codec

    dec = codec.FrameDecoder()

    def tick(k: int) -> None:
        dec.feed(codec.encode_data(k, k * 10_000, (400 + k % 7, 380, 120)))

    return tick


def part_motor() -> Callable[[int], None]:
    """The motor plant: a reference and a measurement 10 ms apart."""
    from hardware.sim.motor import MotorPlant

    m = MotorPlant()

    def tick(k: int) -> None:
        t = k * TICK_S
        m.measure(t)
        m.set_reference(_levels(k), t)

    return tick


def part_world() -> Callable[[int], None]:
    """The whole simulated world (motor, participant, inverse FSR chain) stepped 10 ms."""
    clock, _p, world = _rig("bench-world")

    def tick(k: int) -> None:
        clock.sleep_until(k * TICK_S)
        t = clock.now()
        world.adc_counts(t)
        world.measure(t)
        world.set_reference(_levels(k), t)

    return tick


def part_drivers() -> Callable[[int], None]:
    """Both production drivers over the emulated ports (codecs, emulators and world inside)."""
    from hardware.fsr.driver import FsrBoard
    from hardware.qb.driver import SoftHand

    clock, _p, _world = _rig("bench-drivers")
    hand = SoftHand("qbsim://bench-drivers", clock=clock)
    board = FsrBoard("fsrsim://bench-drivers?rate=100", clock=clock)
    hand.connect()
    board.connect()
    hand.activate()
    t0 = clock.now()

    def tick(k: int) -> None:
        clock.sleep_until(t0 + k * TICK_S)
        board.poll()
        board.latest()
        hand.read_state()
        hand.set_reference(_levels(k))

    return tick


def part_loop_logic() -> Callable[[int], None]:
    """The loop's own work without devices: sensor chain, delay line, envelope, controller."""
    from hardware.base import HandLimits, SensorSample
    from orchestrator.control.controllers import PRESETS
    from orchestrator.control.delay import DelayLine
    from orchestrator.control.force_map import ForceMap
    from orchestrator.control.modes import ControllerMode, TickInputs
    from orchestrator.control.safety import SafetyEnvelope, SafetyLimits
    from orchestrator.control.sensor_chain import SensorChain

    chain, delay, fmap = SensorChain(), DelayLine(0.12), ForceMap()
    env = SafetyEnvelope(SafetyLimits(), HandLimits())
    env.set_participant(10000, fmap)
    mode = ControllerMode(PRESETS["C4"], fmap, 10000)

    def tick(k: int) -> None:
        t = k * TICK_S
        s = SensorSample((400 + k % 7, 380, 120), k, k * 10_000, t)
        r = chain.evaluate(s.raw)
        delay.push(t, r.F_h)
        inp = TickInputs(t, s, r.fsr_n, r.F_h, delay.value_at(t), r.contact, 9500, 120)
        env.check(inp, 0.0)
        env.command(mode.step(inp), t)

    return tick


def part_row(folder: Path) -> Callable[[int], None]:
    """One trial CSV row written (and flushed every 100 ms of clock time) by TrialWriter."""
    from hardware.base import SensorSample
    from orchestrator.control.clock import VirtualClock
    from orchestrator.control.loop import TickRecord
    from orchestrator.control.modes import TickInputs
    from orchestrator.recording.session import CLOCK_COLUMNS, TRIAL_COLUMNS, TrialWriter

    clock = VirtualClock()
    writer = TrialWriter(folder / "bench-row.csv", [*TRIAL_COLUMNS, *CLOCK_COLUMNS],
                         clock=clock)  # the columns a session's trial file has

    def tick(k: int) -> None:
        t = k * TICK_S
        clock.sleep_until(t)
        s = SensorSample((400 + k % 7, 380, 120), k, k * 10_000, t, t - 1.3e-6)
        inp = TickInputs(t, s, (12.345678901, 10.1234567, 3.3), 22.469135601, 21.9, True,
                         9512, 131)
        writer.write(TickRecord(inp, 9600, 19.3456789, None, 0.0), phase="user_study",
                     trial=3, controller="C4")

    return tick


def parts(folder: Path, n: int = 3000) -> list[tuple[str, float]]:
    """(name, seconds per tick) of each part, and of the last three run one after the other
    (a loop's tick runs them together: the sum of the parts alone understates it)."""
    drivers, logic, row = part_drivers(), part_loop_logic(), part_row(folder)

    def together(k: int) -> None:
        drivers(k)
        logic(k)
        row(k)

    return [
        ("qb codec (2 requests + 1 reply)", _per_call(part_qb_codec(), n)),
        ("fsr codec (1 sample frame)", _per_call(part_fsr_codec(), n)),
        ("motor plant, 10 ms", _per_call(part_motor(), n)),
        ("world (motor+participant+FSRs), 10 ms", _per_call(part_world(), n)),
        ("drivers over emulated ports (all above)", _per_call(drivers, n)),
        ("loop logic (chain, delay, envelope, mode)", _per_call(logic, n)),
        ("trial CSV row", _per_call(row, n)),
        (TOGETHER, _per_call(together, n)),
    ]


TOGETHER = "drivers + loop logic + row, one after another"


MUST_RUN = ("qb codec", "fsr codec", "world", "loop logic", "trial CSV row")


def main() -> int:
    urls.register()  # the emulated ports below (qbsim://, fsrsim://, fault://)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--protocol", type=Path, default=ROOT / "protocols" / "user_study.yaml")
    parser.add_argument("--participants", type=int, default=1)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        sim = wall = cpu = setup = 0.0
        for k in range(args.participants):
            s, w, c, before = dry_run(args.protocol, f"bench{k:02d}", Path(tmp))
            sim, wall, cpu, setup = sim + s, wall + w, cpu + c, setup + before
        breakdown = parts(Path(tmp))
    speed = sim / wall
    bsim, bwall = bare_loop(60.0)
    bare = bsim / bwall
    ticks = sim / TICK_S
    py_calls, c_calls = calls_per_tick()
    call_us = empty_call_s() * 1e6
    print(f"user-study dry run: {sim:.0f} simulated s in {wall:.2f} wall s ({cpu:.2f} CPU s) "
          f"= {speed:.0f}x real time (CPU: {sim / cpu:.0f}x; "
          f"target {TARGET:.0f}x: {speed / TARGET:.2f} of it)")
    print(f"  of which setup before the first tick: {setup:.2f} s ({setup / wall:.0%}); "
          f"at {TARGET:.0f}x the whole run would have {sim / TARGET:.2f} s")
    print(f"bare loop over the same emulated rig: {bare:.0f}x real time; "
          f"the dry run runs at {speed / bare:.2f} of the bare loop's speed")
    tick_us = (wall - setup) / ticks * 1e6
    budget_us = TICK_S / TARGET * 1e6
    print(f"one 10 ms tick: {tick_us:.1f} us in the dry run, {bwall / (bsim / TICK_S) * 1e6:.1f}"
          f" us in the bare loop; the {TARGET:.0f}x target is {budget_us:.0f} us")
    print("the parts of a tick, each timed alone (best of 3):")
    for name, per in breakdown:
        us = per * 1e6
        print(f"  {name:<44} {us:7.2f} us  ({us / tick_us:5.1%} of a dry-run tick)")
    alone = sum(per for name, per in breakdown[4:7]) * 1e6
    print(f"  the last three alone sum to {alone:.1f} us; run together they take "
          f"{breakdown[7][1] * 1e6 / alone:.2f}x that (caches shared with the rest of a tick)")
    must = sum(per for name, per in breakdown if name.startswith(MUST_RUN)) * 1e6
    print(f"  codecs + world + loop logic + row alone: {must:.1f} us = {must / budget_us:.2f} of "
          f"the {budget_us:.0f} us budget, before any driver, port, emulator or orchestrator")
    print(f"a bare-loop tick makes {py_calls:.0f} Python calls and {c_calls:.0f} builtin calls; "
          f"an empty Python call costs {call_us * 1000:.0f} ns here, so the calls alone take "
          f"{py_calls * call_us:.1f} us")
    return 0 if speed >= TARGET else 1


if __name__ == "__main__":
    raise SystemExit(main())
