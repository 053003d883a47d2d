"""Time beacons: after ``K<hz>`` the board sends its ``micros()`` between samples, on an idle
line only, and the driver feeds them to the clock fit (firmware/README.md, docs/model.md)."""

from __future__ import annotations

import itertools
from unittest import mock

import pytest

from hardware.fsr import codec
from hardware.fsr.driver import BEACON_HZ, FsrBoard
from hardware.fsr.emulator import BEACON_WIRE_US, ConstantCounts, FsrBoardEmulator
from hardware.sim import registry
from orchestrator.control.clock import VirtualClock

BYTE_US = 10e6 / 115200


def frames_after(board: FsrBoardEmulator, clock: VirtualClock, command: bytes,
                 seconds: float) -> list[codec.Frame]:
    decoder = codec.FrameDecoder()
    decoder.feed(board.read(1 << 16))
    board.write(command)
    clock.advance(seconds)
    return decoder.feed(board.read(1 << 20))


def test_beacons_go_out_between_samples_only_once_the_line_is_idle_and_as_often_as_asked():
    clock = VirtualClock(2.0)
    board = FsrBoardEmulator(ConstantCounts((1, 2, 3)), clock, 100, 3, wire_baud=115200)
    board.reset()
    frames = frames_after(board, clock, b"K500\n", 1.0)
    assert frames[0] == codec.Reply("K", ("500",))
    timed = [f for f in frames if type(f) in (codec.DataFrame, codec.Beacon)]
    beacons = [f for f in timed if type(f) is codec.Beacon]
    samples = [f for f in timed if type(f) is codec.DataFrame]
    assert len(samples) == 100 and 3 * 100 <= len(beacons) <= 4 * 100
    for prev, frame in itertools.pairwise(timed):
        busy = len(codec.encode(prev)) * BYTE_US  # the line is not free before this
        assert frame.t_us >= prev.t_us + busy - 1
    for a, b in itertools.pairwise(beacons):
        assert b.t_us - a.t_us >= 1_000_000 // 500
    due = [s.t_us for s in samples]
    for beacon in beacons:  # never one that would still be sending when a sample is due
        following = next((d for d in due if d > beacon.t_us), None)
        assert following is None or following - beacon.t_us > BEACON_WIRE_US


def test_beacons_stop_on_k0_are_off_after_a_reset_and_a_rate_past_the_limit_is_refused():
    clock = VirtualClock(2.0)
    board = FsrBoardEmulator(ConstantCounts((1, 2, 3)), clock, 100, 3)
    board.reset()
    assert any(type(f) is codec.Beacon for f in frames_after(board, clock, b"K250\n", 0.1))
    stopped = frames_after(board, clock, b"K0\n", 0.1)
    assert codec.Reply("K", ("0",)) in stopped
    assert not any(type(f) is codec.Beacon for f in stopped)
    for refused in (b"K1001\n", b"K\n"):
        assert codec.Reply("E", ("beacon",)) in frames_after(board, clock, refused, 0.01)
    frames_after(board, clock, b"K500\n", 0.01)
    board.reset()
    assert not any(type(f) is codec.Beacon for f in frames_after(board, clock, b"", 0.1))


@pytest.fixture
def drifting():
    clock = VirtualClock(3.0)
    registry.register("beacons", registry.SimRig(clock, sensors=ConstantCounts((1, 2, 3))))
    yield clock
    registry.unregister("beacons")


def run(board: FsrBoard, clock: VirtualClock, seconds: float) -> None:
    emulator = board._serial.board  # type: ignore[union-attr]
    end = clock.now() + seconds
    while clock.now() < end:
        clock.sleep_until(min(end, emulator.next_frame_time()))
        board.poll()


def test_the_driver_asks_a_board_with_a_clock_of_its_own_for_beacons_and_fits_them(drifting):
    board = FsrBoard("fsrsim://beacons?drift_ppm=200&usb_delay_ms=3", clock=drifting)
    board.connect()
    run(board, drifting, 2.0)
    samples = board.drain()
    assert board.beacon_hz == BEACON_HZ
    assert board.beacons >= 3 * len(samples)
    assert board.clock_fit is not None
    # the fit also saw the few samples sent while the driver configured the board
    assert 0 <= board.clock_fit.frames - len(samples) - board.beacons <= 5
    board.close()


def test_the_simulated_rig_on_the_hosts_clock_sends_no_beacons(drifting):
    board = FsrBoard("fsrsim://beacons", clock=drifting)
    board.connect()
    run(board, drifting, 0.5)
    assert board.beacon_hz == 0 and board.beacons == 0
    fit = board.clock_fit
    assert fit is not None and 0 <= fit.frames - len(board.drain()) <= 5
    board.close()


def test_a_board_whose_firmware_predates_beacons_is_fitted_on_its_samples_alone(drifting):
    handle = FsrBoardEmulator._handle

    def old_firmware(self: FsrBoardEmulator, cmd: bytes) -> None:
        if cmd.startswith(b"K"):  # firmware 1.0.0 before beacons: an unknown command
            self._out += codec.encode_reply("E", "command")
        else:
            handle(self, cmd)

    with mock.patch.object(FsrBoardEmulator, "_handle", old_firmware):
        board = FsrBoard("fsrsim://beacons?drift_ppm=200&usb_delay_ms=3", clock=drifting)
        board.connect()
        run(board, drifting, 1.0)
    assert board.beacon_hz == 0 and board.beacons == 0
    samples = board.drain()
    assert len(samples) >= 95
    assert board.clock_fit is not None and 0 <= board.clock_fit.frames - len(samples) <= 5
    board.close()


def test_a_beacon_rate_the_board_cannot_send_is_refused_before_connecting():
    with pytest.raises(ValueError, match="beacon rate 1001 Hz outside the board's 0..1000 Hz"):
        FsrBoard("fsrsim://", clock=VirtualClock(), beacon_hz=1001)


@pytest.mark.parametrize("seed", [1, 2])
def test_an_emulator_handing_frames_over_late_never_lets_one_arrive_before_it_was_sent(seed):
    """In its own process the emulator stamps a frame when it hands it over; handed over in
    bursts (its process woke late), beacons 2 ms apart with up to 3 ms of USB delay each must
    still leave one after another, each stamped before its last byte can have arrived."""
    clock = VirtualClock(1.0)
    board = FsrBoardEmulator(ConstantCounts((1, 2, 3)), clock, 100, 3, drift_ppm=200.0,
                             usb_delay_s=3e-3, seed=seed, wire_baud=115200, stamp_on_send=True)
    board.reset()
    decoder = codec.FrameDecoder()
    decoder.feed(board.read(4096))
    board.write(b"K500\n")
    timed: list[tuple[float, codec.Frame]] = []
    for k in range(1, 200):
        clock.sleep_until(1.0 + k * 0.007)  # woken every 7 ms: bursts of several frames
        for f in decoder.feed(board.read(1 << 16)):
            if type(f) in (codec.DataFrame, codec.Beacon):
                timed.append((clock.now(), f))
    assert sum(type(f) is codec.Beacon for _, f in timed) > 2 * sum(
        type(f) is codec.DataFrame for _, f in timed)
    for arrived, f in timed:  # stamps and wire times are whole microseconds: 2 us of rounding
        sent = board.host_time_of(f.t_us)
        assert arrived - len(codec.encode(f)) * BYTE_US / 1e6 >= sent - 2e-6
    for (_, a), (_, b) in itertools.pairwise(timed):
        assert b.t_us >= a.t_us + len(codec.encode(a)) * BYTE_US * (1 + 200e-6) - 1
