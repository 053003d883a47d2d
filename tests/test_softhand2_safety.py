"""Safety on both motors of a SoftHand 2: the envelope's clamp and rate limit reach each motor
through the synergies, a current trip on one motor opens both, ``x`` opens both, and the
guardian's bytes open both, seen on the emulator (in process and in its own process)."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from hardware.fsr.driver import FsrBoard
from hardware.qb import synergy
from hardware.qb.softhand2 import SoftHand2
from hardware.qb.softhand2_emulator import INF, SUP, SoftHand2Emulator
from hardware.sim import registry
from hardware.urls.protocol_qbsim import emulator_for
from orchestrator.control.clock import MonotonicClock
from orchestrator.control.controllers import PRESETS
from orchestrator.control.delay import DelayLine
from orchestrator.control.force_map import ForceMap
from orchestrator.control.loop import ControlLoop
from orchestrator.control.modes import ControllerMode, HoldPosition
from orchestrator.control.safety import SafetyEnvelope, SafetyLimits
from orchestrator.control.sensor_chain import SensorChain
from orchestrator.devices import build_device_registry
from tests.conftest import read_line_matching, stop_process
from tests.sim_drive import make_world

REPO = Path(__file__).resolve().parents[1]


@contextmanager
def softhand2_rig(name: str, direction: float = 0.0) -> Iterator[tuple]:
    """A simulated participant behind the SoftHand 2 driver and the FSR board driver."""
    world = make_world("P07", 3)
    name = world.register(name)
    url = f"qbsim://{name}?id=1&device=softhand2"
    hand = SoftHand2(url, clock=world.clock, direction=direction)
    board = FsrBoard(f"fsrsim://{name}?rate=100", clock=world.clock, rate_hz=100)
    try:
        hand.connect()
        hand.activate()
        board.connect()
        emu = emulator_for(url)
        assert isinstance(emu, SoftHand2Emulator)
        yield world, hand, board, emu
    finally:
        board.close()
        hand.close()
        registry.unregister(name)


def loop_on(world, hand, board, mode, limits=SafetyLimits(), on_tick=None):  # noqa: B008
    q0 = world.participant.profile.q0
    env = SafetyEnvelope(limits, hand.limits)
    env.set_participant(q0, ForceMap())
    return env, ControlLoop(clock=world.clock, rate_hz=100, hand=hand, board=board,
                            chain=SensorChain(), delay=DelayLine(0.12), envelope=env,
                            mode=mode, on_tick=on_tick)


def test_a_current_trip_on_motor_2_alone_opens_both_motors():
    with softhand2_rig("sh2-trip") as (world, hand, board, emu):
        q0 = world.participant.profile.q0
        recs = []

        def tick(rec):
            recs.append(rec)
            if len(recs) == 300:
                emu.hand.jam(2, 900)  # motor 2 stalls against something; motor 1 does not

        env, loop = loop_on(world, hand, board,
                            ControllerMode(PRESETS["C4"], ForceMap(), q0=q0), on_tick=tick)
        world.set_task("handshakes", world.clock.now(), "C4", planned=True)
        res = loop.run(max_ticks=1000)
        assert res.trip is not None and res.trip.reason.startswith("motor 2 current "), res
        last = recs[-1].inputs.motors
        assert abs(last[0].current_ma) <= 740 < abs(last[1].current_ma)
        assert recs[-1].q_ref == 0
        assert emu.refs == [0, 0]  # both motors were sent to rest
        world.clock.sleep_until(world.clock.now() + 1.5)
        assert emu.hand.positions(world.clock.now()) == (0, 0)


@pytest.mark.parametrize("m", [0.0, 0.6])
def test_the_rate_limit_and_the_clamp_reach_each_motor(m):
    with softhand2_rig(f"sh2-rate-{m}", direction=m) as (world, hand, board, emu):
        recs = []
        limits = SafetyLimits(q_max=12000, rate_limit_ticks_per_s=5000)
        env, loop = loop_on(world, hand, board, HoldPosition(19000), limits, recs.append)
        loop.run(max_ticks=400)
        step = 5000 * 0.01
        refs = [tuple(s.reference for s in r.inputs.motors) for r in recs]
        for (a1, a2), (b1, b2) in zip(refs, refs[1:], strict=False):
            assert b1 - a1 <= (1 + abs(m)) / 2 * step + 1
            assert b2 - a2 <= (1 + abs(m)) / 2 * step + 1
        assert max(r.q_ref for r in recs) == 12000  # held at the protocol's q_max
        assert refs[-2] == synergy.references_for_ticks(12000, m, INF, SUP)
        assert emu.refs == [0, 0]  # and opened on the way out


def test_x_opens_both_motors_at_once_from_another_thread():
    with softhand2_rig("sh2-x", direction=-0.4) as (world, hand, board, emu):
        env, loop = loop_on(world, hand, board, HoldPosition(9000))
        seen = []

        def tick(rec):
            if len(seen) == 0 and rec.q_ref == 9000:
                seen.append(list(emu.refs))
                # what the orchestrator's emergency path does on x: under the envelope's
                # lock, trip and open the hand, from a thread of its own
                def press_x():
                    with env.lock:
                        env.trip("operator pressed x", "operator", world.clock.now())
                        hand.open()
                        seen.append(list(emu.refs))
                worker = threading.Thread(target=press_x)
                worker.start()
                worker.join()
        loop.on_tick = tick
        res = loop.run(max_ticks=600)
    assert seen[0] == list(synergy.references_for_ticks(9000, -0.4, INF, SUP))
    assert seen[1] == [0, 0]
    assert res.trip is not None and res.trip.source == "operator"


def test_the_guardian_bytes_open_both_motors_of_the_emulator_in_its_own_process():
    guard = build_device_registry(False).hand("softhand2").guardian_open({"id": 1})
    emu = subprocess.Popen([sys.executable, "-m", "orchestrator", "emulate", "qb-hand",
                            "--device", "softhand2"], stdout=subprocess.PIPE,
                           stderr=subprocess.DEVNULL, text=True, cwd=REPO,
                           env={**os.environ, "PYTHONPATH": str(REPO)})
    try:
        port = read_line_matching(emu.stdout, r"/dev/pts/\d+", 10)
        hand = SoftHand2(port, clock=MonotonicClock(), direction=0.5)
        hand.connect()
        try:
            hand.activate()
            hand.set_reference(15000)
            assert hand.read_inputs() == synergy.references_for_ticks(15000, 0.5, INF, SUP)
            # half a frame first: the guardian may cut into a frame the run was writing
            fd = hand.guardian_fd()
            assert fd is not None
            os.write(fd, bytes.fromhex("3A3A0106 82 25"))
            os.write(fd, guard.first)
            os.write(fd, guard.repeat)
            assert hand.read_inputs() == (0, 0)
            hand.clock.sleep_until(hand.clock.now() + 1.5)
            state = hand.read_state()
            assert [s.position for s in state.motors] == [0, 0]
        finally:
            hand.close()
    finally:
        stop_process(emu)


def test_the_guardian_process_opens_both_motors_of_a_silent_runs_softhand_2(tmp_path):
    """The guardian in its own process, given the softhand2 kind's bytes, acts on a run
    whose loop went silent: both motors of the in-process emulator are sent to 0."""
    from types import SimpleNamespace

    from hardware import urls
    from orchestrator.control.guardian_link import GuardianLink

    urls.register()
    guard = build_device_registry(False).hand("softhand2").guardian_open({"id": 1})
    url = "qbsim://?id=1&device=softhand2"
    hand = SoftHand2(url, clock=MonotonicClock(), direction=-0.5)
    hand.connect()
    hand.activate()
    hand.set_reference(12000)
    device = hand._ser.emulator  # type: ignore[union-attr]
    assert device.refs == list(synergy.references_for_ticks(12000, -0.5, INF, SUP))
    came = threading.Event()
    link = GuardianLink.start(hand_fd=hand.guardian_fd(), open_first=guard.first,
                              open_repeat=guard.repeat, session_dir=tmp_path,
                              timeout_s=0.15, clock=MonotonicClock(), port=url,
                              on_trouble=lambda why, ev: came.set())
    try:
        link.arm(SimpleNamespace(beat=None), link.on_trouble)
        assert came.wait(5.0)  # no heartbeat after arming: the guardian acts
        deadline = time.monotonic() + 5
        while device.refs != [0, 0] and time.monotonic() < deadline:
            time.sleep(0.01)
        assert device.refs == [0, 0]
    finally:
        link.close()
        hand.close()
