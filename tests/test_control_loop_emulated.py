"""The control loop through the production drivers and the emulators (qbsim://, fsrsim://)
of a simulated participant, on the virtual clock: a real C4 handshake, safely bounded."""

from __future__ import annotations

import pytest

from orchestrator.control.controllers import PRESETS
from orchestrator.control.delay import DelayLine
from orchestrator.control.force_map import ForceMap
from orchestrator.control.loop import ControlLoop
from orchestrator.control.modes import ControllerMode
from orchestrator.control.safety import SafetyEnvelope, SafetyLimits
from orchestrator.control.sensor_chain import SensorChain
from tests.sim_drive import emulated_rig


@pytest.fixture
def rig():
    with emulated_rig("P07", 3, "control-loop-emulated") as devices:
        yield devices


def test_c4_handshakes_through_the_emulators_stay_in_the_envelope_and_end_open(rig):
    world, hand, board = rig
    clock = world.clock
    q0 = world.participant.profile.q0
    fm = ForceMap()
    env = SafetyEnvelope(SafetyLimits(), hand.limits)
    env.set_participant(q0, fm)
    recs = []
    loop = ControlLoop(clock=clock, rate_hz=100, hand=hand, board=board, chain=SensorChain(),
                       delay=DelayLine(0.12), envelope=env,
                       mode=ControllerMode(PRESETS["C4"], fm, q0=q0), on_tick=recs.append)
    world.set_task("handshakes", clock.now(), "C4", planned=True)
    res = loop.run(max_ticks=3000)  # 30 s of virtual time
    assert res.reason == "max ticks" and res.trip is None, res.reason
    touching = [r for r in recs if r.inputs.contact]
    assert len(touching) > 100  # the simulated participant did shake hands
    assert all(r.q_ref <= env.upper for r in recs)
    assert max(r.q_ref for r in touching) > q0  # the controller squeezed back past q0
    # in contact the command is the force map of C4's target on the delayed F_h
    for r in touching[50:60]:
        want = fm.q_ref(PRESETS["C4"].target(r.inputs.F_h_delayed), q0)
        assert r.F_r == pytest.approx(PRESETS["C4"].target(r.inputs.F_h_delayed))
        assert r.q_ref <= int(want)
    assert world.motor.reference == 0  # the loop opened the hand on its way out
    assert loop.stats.missed == 0
