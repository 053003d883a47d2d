"""SimWorld behind the production drivers and the in-process emulators (qbsim://, fsrsim://):
what the orchestrator would read is the simulated truth."""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.control.sensor_chain import SensorChain
from tests.sim_drive import emulated_rig


@pytest.fixture
def rig():
    with emulated_rig("P13", 3, "sim-world-emulated", channels=4) as devices:
        yield devices


def test_drivers_read_the_simulated_forces_closure_and_load_cell(rig):
    world, hand, board = rig
    clock, chain = world.clock, SensorChain()
    world.set_task("mirror", clock.now())
    rows = []
    t0 = clock.now()
    high = world.participant.profile.q0 + 2000  # ~16 N: inside the FSRs' range for any q0
    for k in range(1, 601):  # 6 s: 3 s at 8000, 3 s higher, shaped like the step trial
        t = t0 + k * 0.01
        clock.sleep_until(t)
        hand.set_reference(8000 if k <= 300 else high)
        state = hand.read_state()
        board.poll()
        sample = board.latest()
        rows.append((k, chain.evaluate(sample.raw).F_h, world.true_F_h(t), state.q_output,
                     world.position(t), sample.raw[3]))
    k, F_h, truth, q_read, q_true, cell = (np.array(c) for c in zip(*rows, strict=True))
    hold = k > 450  # the settled second half of the high hold
    assert F_h[hold].mean() == pytest.approx(truth[hold].mean(), rel=0.03)
    assert F_h[hold].mean() > 10.0  # the hand is squeezed and squeezes back
    assert np.abs(q_read - q_true).max() <= 201  # one 10 ms tick of travel at most
    assert (cell[hold] * world.load_cell.newton_per_count).mean() == pytest.approx(
        truth[hold].mean(), rel=0.03
    )
    q0 = world.participant.profile.q0
    early = (k > 100) & (k <= 300)  # at 8000, below every q0 from the thesis's map
    assert q0 > 8000 and (F_h[early] == 0.0).all()
