"""SimWorld: where the hand meets the participant, what the motor and the sensors then see."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hardware.fsr.model import THESIS_FORCE_MAP, THESIS_FSR_CUBIC, FsrConversion
from hardware.sim import registry
from hardware.sim.fsr_physics import LoadCell
from hardware.sim.world import SimWorld
from orchestrator.control.clock import VirtualClock
from orchestrator.control.sensor_chain import SensorChain
from orchestrator.simulation import population
from orchestrator.simulation.participant import ParticipantProfile, SimulatedParticipant
from tests.sim_drive import make_world, run_closed_loop

CHAIN = SensorChain()


def ramp(world: SimWorld, q_from: float, q_to: float, ticks_per_s: float, rate_hz: float = 100):
    """Close the hand slowly, sampling (q_output, contact from the ADC) at each tick."""
    samples = []
    t = world.clock.now()
    q_ref = q_from
    while q_ref < q_to:
        t += 1.0 / rate_hz
        q_ref += ticks_per_s / rate_hz
        world.clock.sleep_until(t)
        world.set_reference(round(q_ref), t)
        q, _ = world.measure(t)
        samples.append((q, CHAIN.evaluate(world.adc_counts(t)).contact, world.contact(t)))
    return samples


def settle(world: SimWorld, q_ref: int, seconds: float) -> float:
    t = world.clock.now()
    world.set_reference(q_ref, t)
    t += seconds
    world.clock.sleep_until(t)
    return t


def test_same_seed_gives_the_same_trace_and_another_seed_another():
    def trace(seed: int):
        world = make_world("P03", seed)
        world.set_task("handshakes", 0.0, "C4", planned=True)
        tr = run_closed_loop(world, "C4", lambda t: t >= 20.0)
        return tr.raw, tr.q, tr.current

    first = trace(11)
    assert trace(11) == first
    assert trace(12) != first
    assert any(r != (0, 0, 0) for r in first[0])  # the trace is not trivially empty


def test_the_trace_does_not_depend_on_who_asks_when():
    """Lazy integration on a fixed grid: extra or fewer questions change nothing."""

    def trace(extra_questions: bool):
        world = make_world("P04", 5)
        world.set_task("mirror", 0.0)
        out = []
        for k in range(1, 400):
            t = k * 0.01
            if k % 100 == 1:
                world.set_reference(15000 if (k // 100) % 2 == 0 else 8000, t)
            if extra_questions:
                world.measure(t - 0.003)
                world.true_F_r(t)
                world.measure(t)
            out.append(world.adc_counts(t))
        return out

    assert trace(True) == trace(False)


def test_passive_hand_reads_contact_only_past_q0():
    world = make_world("P05", 3)
    q0 = world.participant.profile.q0
    world.set_task("still", 0.0)
    samples = ramp(world, 0, q0 + 400, ticks_per_s=1000)
    assert all(not chain and not truth for q, chain, truth in samples if q <= q0)
    first = min(q for q, chain, _ in samples if chain)
    assert q0 < first <= q0 + 40  # the palm preload: within a few tens of ticks
    assert all(chain and truth for q, chain, truth in samples if q >= q0 + 40)


def test_past_q0_the_robot_force_follows_the_force_map_and_loads_the_motor():
    world = make_world("P06", 3)
    q0 = world.participant.profile.q0
    world.set_task("still", 0.0)  # hand in, lying still
    for F in (5.0, 17.4, 34.2):
        t = settle(world, round(q0 + THESIS_FORCE_MAP(F)), 1.5)
        assert world.true_F_r(t) == pytest.approx(F, abs=0.05)
    _, ma_loaded = world.measure(t)
    world.set_task("idle", t)  # hand out at the same closure: nothing to push against
    t = settle(world, round(q0 + THESIS_FORCE_MAP(34.2)), 0.5)
    _, ma_free = world.measure(t)
    assert world.true_F_r(t) == 0.0
    assert ma_loaded - ma_free == pytest.approx(world.motor.ma_per_newton * 34.2, rel=0.02)


def test_hand_out_reads_zero_on_every_channel_even_closed():
    world = make_world("P07", 3, channels=4)
    world.set_task("idle", 0.0)
    t = settle(world, 19000, 2.0)
    assert world.adc_counts(t) == (0, 0, 0, 0)
    assert not world.contact(t) and world.true_F_h(t) == 0.0


def test_mirroring_in_a_step_trial_lags_by_the_reaction_time_then_tracks_the_felt_force():
    # steady (no drift) so a 2 s mean is exact; a closure below the mirror's saturation
    prof = dataclasses.replace(population.draw("P08", 3), drift_rel=0.0)
    world = SimWorld(VirtualClock(), SimulatedParticipant(prof))
    world.set_task("mirror", 0.0)
    world.set_reference(round(prof.q0 + THESIS_FORCE_MAP(25.0)), 0.0)
    ts = np.arange(1, 501) * 0.01
    F_r, squeeze = np.array([(world.true_F_r(t), world.true_squeeze(t)) for t in ts]).T
    t_felt = ts[np.argmax(F_r > 0.0)]
    t_squeeze = ts[np.argmax(squeeze > 0.05)]
    assert t_squeeze - t_felt == pytest.approx(prof.reaction_s, abs=0.03)
    hold = ts > 3.0  # transient over (the thesis drops the first TW = 1 s of a hold)
    assert squeeze[hold].mean() == pytest.approx(prof.mirror_gain * F_r[hold].mean(), rel=0.05)
    assert squeeze[hold].std() > 0.0  # the tremor is there


def test_users_follow_the_robot_under_open_loop_control_as_the_consensus_model_predicts():
    means = {}
    for name, F_r in (("C2", 17.4), ("C3", 34.2)):
        # one F_int_h for every handshake, so the law can be checked handshake by handshake
        prof = dataclasses.replace(population.draw("P09", 3), grip_cv=0.0,
                                   force_scale=1.0, fatigue_per_min=0.0, drift_rel=0.0,
                                   max_grip_n=80.0)
        world = SimWorld(VirtualClock(), SimulatedParticipant(prof))
        world.set_task("handshakes", 0.0, name, planned=True)
        tr = run_closed_loop(world, name, world.participant.wants_trial_end)
        # the settled part of each handshake: from 1.2 s in (closing + reaction + grip lag)
        steady = [
            f
            for start, end in world.handshake_log()
            for f, t in zip(tr.true_F_h, tr.t, strict=True)
            if start + 1.2 <= t < end
        ]
        assert len(steady) > 100
        means[name] = float(np.mean(steady))
        predicted = (prof.force_scale * prof.w_h + world.palm_coupling) * F_r + (
            prof.force_scale * (1 - prof.w_h) * prof.F_int)
        assert means[name] == pytest.approx(predicted + world.palm_preload_n, rel=0.1)
    assert means["C3"] > means["C2"] + 3.0


def test_load_cell_channel_lets_the_fsr_calibration_recover_the_thesis_cubic():
    world = make_world("P10", 3, channels=4, load_cell=LoadCell(newton_per_count=0.1))
    world.set_task("palm", 0.0)
    conv = FsrConversion()
    xs, loads = [], []
    for k in range(1, 2001):  # 20 s at 100 Hz, as one run of the thesis's calibration
        raw = world.adc_counts(k * 0.01)
        xs.append(conv.gram_force(raw[0]) + conv.gram_force(raw[1]))
        loads.append(world.load_cell.force(raw[3]))
    x, y = np.array(xs), np.array(loads)
    assert (y > 20).any() and (y == 0).any()  # grasps and releases
    coef, *_ = np.linalg.lstsq(np.column_stack([x**3, x**2, x]), y, rcond=None)
    for probe in (200.0, 600.0, 1000.0):
        fitted = coef[0] * probe**3 + coef[1] * probe**2 + coef[2] * probe
        assert fitted == pytest.approx(THESIS_FSR_CUBIC(probe), rel=0.03)


def test_register_makes_the_world_the_rigs_hand_and_sensors():
    world = make_world("P11", 3)
    name = world.register("test-sim-world")
    try:
        rig = registry.lookup(name)
        assert rig.hand is world and rig.sensors is world and rig.clock is world.clock
    finally:
        registry.unregister(name)


def test_a_world_on_its_own_motor_keeps_that_motor_and_plugs_in_the_load():
    from hardware.sim.motor import MotorPlant

    motor = MotorPlant(speed_ticks_per_s=5000.0)
    profile = ParticipantProfile(q0=9000)
    world = SimWorld(VirtualClock(), SimulatedParticipant(profile), motor=motor)
    world.set_task("still", 0.0)
    t = settle(world, 9000 + round(THESIS_FORCE_MAP(10.0)), 3.0)
    assert world.motor is motor
    assert motor.load(motor.position(t), t) == pytest.approx(10.0, abs=0.05)


def test_fewer_than_three_channels_is_refused():
    with pytest.raises(ValueError, match="3 FSR channels"):
        make_world("P12", 3, channels=2)


def test_a_task_set_on_the_participant_leaves_the_past_under_the_old_task():
    world = make_world("P14", 3)
    q0 = world.participant.profile.q0
    world.set_task("mirror", 0.0)
    world.set_reference(q0 + 2000, 0.0)
    world.participant.set_task("idle", 5.0)  # straight to the participant, world still at 0
    assert world.true_F_h(5.0) > 5.0  # integrated up to 5 s with the hand in
    assert world.true_F_h(5.01) == 0.0  # then the hand is out


def test_a_participant_lives_in_one_world_only():
    world = make_world("P15", 3)
    with pytest.raises(ValueError, match="already lives"):
        SimWorld(VirtualClock(), world.participant)
