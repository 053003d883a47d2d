"""The SoftHand 2 Motors: its emulator byte for byte (in process and on a pty in its own
process), its homing as the host drives it, and the SoftHand2 driver's closure on both motors."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hardware import urls
from hardware.base import DeviceError, UnsupportedDeviceError
from hardware.qb import codec, synergy
from hardware.qb import softhand2_codec as sh2
from hardware.qb.driver import SoftHand
from hardware.qb.softhand2 import SoftHand2
from hardware.qb.softhand2_emulator import INF, SUP
from hardware.qb.wiretap import read_tap
from hardware.sim.motor import MotorPlant
from hardware.sim.two_motors import softhand2_for
from orchestrator.control.clock import MonotonicClock, VirtualClock
from tests.conftest import read_line_matching, stop_process

REPO = Path(__file__).resolve().parents[1]


def device(clock: VirtualClock | None = None, **kwargs):
    clock = clock or VirtualClock()
    return softhand2_for(MotorPlant(q_max=SUP + INF, t_start=clock.now()), clock, **kwargs)


def one(reply: bytes) -> codec.Frame:
    (f,) = codec.FrameDecoder().feed(reply)
    assert isinstance(f, codec.Frame)
    return f


def test_the_emulator_pings_back_its_softhand_2_serial_number():
    assert device().feed(codec.ping(1)) == bytes.fromhex("3A3A0106 00 03969441 40")
    assert device(firmware=6).feed(codec.ping(1)) == bytes.fromhex("3A3A0102 00 00")


def test_the_emulator_lists_parameter_11_with_four_values():
    params = codec.parse_param_list(device().feed(codec.get_param_list(1)))
    assert params.values(codec.PARAM_POS_LIMITS) == (INF, SUP, INF, SUP)
    assert INF < 0


def test_each_motor_follows_its_own_reference_and_reports_two_encoders_and_a_current():
    clock = VirtualClock()
    emu = device(clock)
    emu.feed(codec.activate(True, 1))
    assert one(emu.feed(codec.get_activate(1))).payload == b"\x03"
    emu.feed(sh2.set_inputs(6000, -2000))
    clock.sleep_until(clock.now() + 2.0)
    assert one(emu.feed(codec.get_inputs(1))).payload == codec.pack_int16(6000, -2000)
    assert emu.feed(codec.get_measurements(1)) == codec.reply_int16(
        codec.CMD_GET_MEASUREMENTS, (6000, 6000, -2000, -2000), 1)
    i1, i2 = sh2.decode_currents(one(emu.feed(codec.get_currents(1))))
    assert i1 == i2 > 0
    emu.hand.jam(2, 900)
    assert sh2.decode_currents(one(emu.feed(codec.get_currents(1)))) == (i1, i2 + 900)
    both = one(emu.feed(codec.get_curr_and_meas(1)))
    assert codec.unpack_int16(both.payload) == (i1, i2 + 900, 6000, 6000, -2000, -2000)


def test_references_beyond_the_limits_are_clamped_per_motor():
    emu = device()
    emu.feed(codec.activate(True, 1))
    emu.feed(sh2.set_inputs(30000, -30000))
    assert one(emu.feed(codec.get_inputs(1))).payload == codec.pack_int16(SUP, INF)


def test_additive_synergies_set_both_motors_and_read_back_from_the_encoders():
    clock = VirtualClock()
    emu = device(clock)
    emu.feed(codec.activate(True, 1))
    emu.feed(sh2.set_synergies(5000, 1000))  # motor refs (6000, 4000)
    assert one(emu.feed(codec.get_inputs(1))).payload == codec.pack_int16(6000, 4000)
    clock.sleep_until(clock.now() + 2.0)
    assert emu.feed(sh2.get_synergies(1)) == codec.reply_int16(sh2.CMD_GET_SYNERGIES,
                                                               (5000, 1000), 1)


def test_the_sum_of_the_motors_drives_the_one_closure_of_the_world():
    clock = VirtualClock()
    closure = MotorPlant(q_max=SUP + INF, t_start=0.0)
    emu = softhand2_for(closure, clock)
    emu.feed(codec.activate(True, 1))
    emu.feed(sh2.set_inputs(*synergy.references_for_ticks(12000, 0.0, INF, SUP)))
    for _ in range(50):
        clock.sleep_until(clock.now() + 0.02)
        p1, p2 = emu.hand.positions(clock.now())
        assert abs(p1 + p2 - closure.position(clock.now())) <= 1  # m = 0: the same motion
    assert closure.position(clock.now()) == pytest.approx(12000, abs=1)


def connected(url: str, clock=None, **kwargs) -> SoftHand2:
    urls.register()
    hand = SoftHand2(url, clock=clock or MonotonicClock(), **kwargs)
    hand.connect()
    return hand


def test_the_driver_reads_four_limits_and_gives_the_run_one_closure_from_0_to_l_plus_L():
    hand = connected("qbsim://?device=softhand2")
    try:
        assert hand.motor_limits == (INF, SUP)
        assert (hand.limits.q_min, hand.limits.q_max) == (0, SUP + INF)
        assert hand.device_type.is_softhand2
    finally:
        hand.close()


def test_homing_at_activate_sends_the_synergies_then_rests_both_motors(tmp_path):
    tap = tmp_path / "hand.tap"
    hand = connected(f"qbsim://?device=softhand2&wiretap={tap}")
    try:
        hand.activate()
        assert hand.homed
        frames = [f for _, f in read_tap(tap)]
    finally:
        hand.close()
    sent = [f for f in frames if f[4] in (sh2.CMD_SET_SYNERGIES, codec.CMD_SET_INPUTS)]
    assert sent == [sh2.set_synergies(0, 0), sh2.set_synergies(INF, 0), sh2.set_inputs(0, 0)]
    last_set = frames.index(sent[1])
    assert frames[last_set + 1:-1] and all(f == sh2.get_synergies(1)
                                           for f in frames[last_set + 1:-1])
    assert frames[-1] == sh2.set_inputs(0, 0)


def test_homing_that_does_not_finish_in_2_s_says_so_and_rests_the_motors():
    from hardware.sim import registry
    from hardware.urls.protocol_qbsim import emulator_for

    clock = VirtualClock()
    registry.register("sh2-slow", registry.SimRig(clock, hand=MotorPlant(), sensors=None))
    hand = connected("qbsim://sh2-slow?device=softhand2", clock=clock)
    emu = emulator_for("qbsim://sh2-slow?device=softhand2")
    # motors that barely move: the winding step cannot reach -1000 within 2 s
    emu.hand.motors = tuple(MotorPlant(q_max=SUP - INF, speed_ticks_per_s=10.0,
                                       q_start=-INF, t_start=clock.now()) for _ in range(2))
    try:
        with pytest.raises(DeviceError, match="homing did not finish: winding both motors"):
            hand.activate()
        assert emu.refs == [0, 0]
        assert not hand.homed
    finally:
        hand.close()
        registry.unregister("sh2-slow")


@pytest.mark.parametrize("m", [0.0, 0.5, -1.0])
def test_a_closure_goes_to_both_motors_through_the_synergies_and_comes_back_measured(m):
    hand = connected("qbsim://?device=softhand2", direction=m)
    try:
        hand.activate()
        hand.set_reference(9500)
        want = synergy.references_for_ticks(9500, m, INF, SUP)
        assert hand.read_inputs() == want
        assert hand.references == want
        hand.clock.sleep_until(hand.clock.now() + 1.5)
        state = hand.read_state()
        assert state.q_output == pytest.approx(9500, abs=2)
        assert [s.position for s in state.motors] == pytest.approx(list(want), abs=2)
        assert [s.reference for s in state.motors] == list(want)
    finally:
        hand.close()


def test_the_driver_clamps_the_closure_into_0_to_l_plus_L():
    hand = connected("qbsim://?device=softhand2")
    try:
        hand.activate()
        hand.set_reference(25000)
        assert hand.read_inputs() == synergy.references_for_ticks(SUP + INF, 0.0, INF, SUP)
        assert hand.clamps == 1
    finally:
        hand.close()


def test_open_sends_both_motors_to_0_from_another_thread():
    import threading

    hand = connected("qbsim://?device=softhand2", direction=0.7)
    try:
        hand.activate()
        hand.set_reference(15000)
        t = threading.Thread(target=hand.open)
        t.start()
        t.join()
        assert hand.read_inputs() == (0, 0)
    finally:
        hand.close()


def test_the_softhand2_driver_refuses_a_one_motor_softhand():
    urls.register()
    for url, why in (("qbsim://?firmware=7", "not a SoftHand 2 Motors .*use the driver "
                                             "`softhand`"),
                     ("qbsim://", "holds 2 values.*one-motor hand; use the driver `softhand`")):
        hand = SoftHand2(url, clock=MonotonicClock())
        with pytest.raises(UnsupportedDeviceError, match=why):
            hand.connect()
        hand.close()


def test_the_softhand_driver_refuses_a_6x_softhand_2_by_its_four_limits():
    urls.register()
    hand = SoftHand("qbsim://?device=softhand2&firmware=6", clock=MonotonicClock())
    with pytest.raises(UnsupportedDeviceError, match="four position limits.*driver `softhand2`"):
        hand.connect()
    hand.close()


def test_the_softhand2_driver_drives_a_6x_softhand_2_found_by_its_four_limits():
    hand = connected("qbsim://?device=softhand2&firmware=6")
    try:
        assert hand.device_type.code is None
        hand.activate()
        assert hand.homed
    finally:
        hand.close()


def test_handshake_emulate_qb_hand_device_softhand2_serves_it_on_a_pty_in_its_own_process():
    emu = subprocess.Popen([sys.executable, "-m", "orchestrator", "emulate", "qb-hand",
                            "--device", "softhand2"], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True, cwd=REPO,
                           env={**os.environ, "PYTHONPATH": str(REPO)})
    try:
        port = read_line_matching(emu.stdout, r"/dev/pts/\d+", 10)
        hand = SoftHand2(port, clock=MonotonicClock(), direction=0.3)
        hand.connect()
        try:
            assert hand.motor_limits == (INF, SUP)
            hand.activate()
            assert hand.homed
            hand.set_reference(8000)
            hand.clock.sleep_until(hand.clock.now() + 1.2)
            state = hand.read_state()
            assert state.q_output == pytest.approx(8000, abs=2)
            assert len(state.motors) == 2
            hand.open()
            assert hand.read_inputs() == (0, 0)
        finally:
            hand.close()
    finally:
        stop_process(emu)
    err = emu.stderr.read() if emu.stderr else ""
    assert "SoftHand 2 Motors, id 1, limits [-3000, 22000]" in err


def test_emulate_refuses_the_one_motor_options_for_a_softhand_2():
    done = subprocess.run([sys.executable, "-m", "orchestrator", "emulate", "qb-hand",
                           "--device", "softhand2", "--q-max", "16000"], capture_output=True,
                          text=True, timeout=60, cwd=REPO, stdin=subprocess.DEVNULL,
                          env={**os.environ, "PYTHONPATH": str(REPO)})
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].startswith(
        "handshake emulate qb-hand: --q-max and --speed are the one-motor SoftHand's")
