"""The FSR driver against the in-process emulator (fsrsim://) on the virtual and the real clock."""

from __future__ import annotations

import itertools

import pytest

from hardware.base import DeviceError, DeviceTimeoutError
from hardware.fsr.driver import FsrBoard
from hardware.fsr.emulator import ConstantCounts
from hardware.sim import registry
from orchestrator.control.clock import MonotonicClock, VirtualClock


class Ramp:
    """Counts that encode the sampling time, so a test can tell which instant was sampled."""

    def adc_counts(self, t: float) -> tuple[int, ...]:
        return (round(t * 1000) % 1024, 500, 1023, 7)


@pytest.fixture
def rig():
    clock = VirtualClock(start=5.0)
    registry.register("fsr-test", registry.SimRig(clock, sensors=Ramp()))
    yield clock
    registry.unregister("fsr-test")


def run_ticks(board: FsrBoard, clock: VirtualClock, seconds: float, dt: float = 0.01) -> list:
    samples = []
    for _ in range(round(seconds / dt)):
        clock.advance(dt)
        board.poll()
        samples += board.drain()
    return samples


def board_time_steps(samples: list) -> set[int]:
    return {b.board_time_us - a.board_time_us for a, b in itertools.pairwise(samples)}


def test_connect_reads_the_banner_and_streams_at_the_requested_rate(rig):
    board = FsrBoard("fsrsim://fsr-test", clock=rig, rate_hz=50)
    board.connect()
    assert not board.threaded  # a virtual clock means the loop polls
    assert board.banner.version == "1.1.0" and board.rate_hz == 50.0
    board.drain()
    samples = run_ticks(board, rig, 1.0)
    assert len(samples) == 50
    assert board_time_steps(samples) == {20_000}
    assert [s.seq for s in samples] == list(range(samples[0].seq, samples[0].seq + 50))
    assert board.stats.frames == 50 and board.stats.dropped == 0 and board.stats.corrupt == 0
    board.close()


def test_samples_carry_the_physics_counts_at_their_board_time(rig):
    board = FsrBoard("fsrsim://fsr-test", clock=rig)
    board.connect()
    boot = rig.now()
    for s in run_ticks(board, rig, 0.2):
        t = boot + s.board_time_us / 1e6
        assert s.raw == Ramp().adc_counts(t)[:3]
        assert s.host_time >= t - 1e-9
    board.close()


def test_four_channels_bring_the_load_cell_along(rig):
    board = FsrBoard("fsrsim://fsr-test", clock=rig, channels=4)
    board.connect()
    samples = run_ticks(board, rig, 0.05)
    assert samples and all(len(s.raw) == 4 and s.raw[3] == 7 for s in samples)
    board.close()


def test_a_rate_change_takes_effect_and_a_ping_is_answered(rig):
    board = FsrBoard("fsrsim://fsr-test", clock=rig, rate_hz=100)
    board.connect()
    run_ticks(board, rig, 0.1)
    assert board.set_rate(20) == 20.0
    board.drain()
    samples = run_ticks(board, rig, 0.5)
    assert len(samples) == 10
    assert board_time_steps(samples) == {50_000}
    assert board.ping() == 0.0  # in process the reply is there as soon as the ping is written
    with pytest.raises(ValueError):
        board.set_rate(1000)
    board.close()


def test_samples_lost_to_a_stalled_reader_are_counted_as_dropped(rig):
    board = FsrBoard("fsrsim://fsr-test", clock=rig)
    board.connect()
    run_ticks(board, rig, 0.1)
    rig.advance(3.0)  # nobody reads for 3 s: the emulated serial buffer keeps only the last 1 s
    board.poll()
    assert 190 <= board.stats.dropped <= 210
    assert board.heartbeat_age() == 0.0
    board.close()


def test_heartbeat_age_grows_while_nothing_arrives(rig):
    board = FsrBoard("fsrsim://fsr-test", clock=rig)
    assert board.heartbeat_age() == float("inf")
    board.connect()
    run_ticks(board, rig, 0.05)
    rig.advance(0.4)
    assert board.heartbeat_age() == pytest.approx(0.4, abs=0.011)
    board.close()


def test_a_board_that_resets_mid_stream_is_configured_again(rig):
    board = FsrBoard("fsrsim://fsr-test", clock=rig, rate_hz=25)
    board.connect()
    run_ticks(board, rig, 0.2)
    board._serial.board.reset()  # brown-out: the emulated board reboots at 100 Hz
    samples = run_ticks(board, rig, 1.0)
    assert board.board_resets == 1
    assert 24 <= len(samples) <= 30  # back at 25 Hz, not the reset default of 100 Hz
    assert board.stats.dropped == 0  # a reset restarts seq; that is not a gap
    board.close()


def test_samples_since_returns_only_newer_ones(rig):
    board = FsrBoard("fsrsim://fsr-test", clock=rig)
    board.connect()
    run_ticks(board, rig, 0.1)
    seq = board.latest().seq
    run_ticks(board, rig, 0.05)
    newer = board.samples_since(seq)
    assert [s.seq for s in newer] == list(range(seq + 1, seq + 6))
    board.close()


def test_an_unknown_rig_or_bad_port_is_a_device_error_naming_the_port():
    with pytest.raises(DeviceError, match="fsrsim://nobody"):
        FsrBoard("fsrsim://nobody", clock=VirtualClock()).connect()
    with pytest.raises(DeviceError, match="/dev/no-such-arduino"):
        FsrBoard("/dev/no-such-arduino", clock=VirtualClock()).connect()


def test_a_silent_board_times_out_naming_the_port_and_what_to_check():
    import os
    import tty

    master, slave = os.openpty()  # a port where nothing answers
    tty.setraw(slave)
    path = os.ttyname(slave)
    clock = MonotonicClock()
    board = FsrBoard(path, clock=clock, banner_timeout_s=0.2, reply_timeout_s=0.1)
    start = clock.now()
    try:
        with pytest.raises(DeviceTimeoutError, match=f"{path}.*fsr_board sketch"):
            board.connect()
    finally:
        os.close(master)
        os.close(slave)
    assert clock.now() - start < 1.0


def test_threaded_mode_on_a_real_clock_fills_latest_by_itself():
    clock = MonotonicClock()
    board = FsrBoard("fsrsim://?counts=11,22,33", clock=clock, rate_hz=100)
    board.connect()
    assert board.threaded
    first = board.wait_for_sample(None, timeout_s=1.0)
    clock.sleep_until(clock.now() + 0.3)
    last = board.latest()
    board.close()
    assert first.raw == (11, 22, 33)
    assert 25 <= last.seq - first.seq <= 35
    assert board.stats.dropped == 0


def test_constant_counts_physics_ignores_time():
    assert ConstantCounts((1, 2, 3)).adc_counts(123.0) == (1, 2, 3)


def test_board_time_keeps_increasing_when_micros_wraps_after_71_minutes(rig):
    board = FsrBoard("fsrsim://fsr-test", clock=rig, rate_hz=1)
    board.connect()
    samples = run_ticks(board, rig, 4400.0, dt=1.0)
    board.close()
    times = [s.board_time_us for s in samples]
    assert all(b - a == 1_000_000 for a, b in itertools.pairwise(times))
    assert times[-1] > 2**32  # past the 32-bit micros() wrap at 4294.97 s


def test_a_closed_board_can_connect_again(rig):
    board = FsrBoard("fsrsim://fsr-test", clock=rig, rate_hz=20)
    board.connect()
    run_ticks(board, rig, 0.2)
    board.close()
    board.connect()  # the port reopens, the emulated board resets and greets again
    assert board.banner is not None and board.rate_hz == 20.0
    assert len(run_ticks(board, rig, 0.5)) == 10
    board.close()
