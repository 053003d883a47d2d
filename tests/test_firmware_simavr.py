"""The real sketch, built with avr-gcc against Debian's Arduino core, run in simavr, driven
through the real FsrBoard driver (docs/hardware.md, "The board in a simulator")."""

from __future__ import annotations

import itertools

import pytest

from hardware.base import DeviceError
from hardware.fsr import codec
from hardware.fsr.driver import FsrBoard
from orchestrator.control.clock import MonotonicClock
from tests.conftest import load_firmware_build

# wall-clock budgets (20 ms, 100 ms): rerun only after a host stall the probe saw
pytestmark = [pytest.mark.avr, pytest.mark.stall_guard]


def expected_counts(mv: int) -> int:
    return mv * 1023 // 5000


def collect(board: FsrBoard, clock: MonotonicClock, seconds: float) -> list:
    board.drain()
    end = clock.now() + seconds
    while clock.now() < end:
        board.poll()
        clock.sleep_until(min(end, clock.now() + 0.01))
    return board.drain()


def test_the_build_is_cached_by_source_hash(avr_firmware):
    elf, harness = avr_firmware
    build = load_firmware_build()
    before = elf.stat().st_mtime_ns, harness.stat().st_mtime_ns
    assert build.build_firmware() == elf and build.build_harness() == harness
    assert (elf.stat().st_mtime_ns, harness.stat().st_mtime_ns) == before


def arrival_interval(board: FsrBoard, clock: MonotonicClock, period_s: float) -> float:
    """Mean host arrival interval over a 0.6 s window; up to three windows, so a passing load
    spike on a shared machine (which starves the simulator) is not read as a wrong rate."""
    for _ in range(3):
        samples = collect(board, clock, 0.6)
        interval = (samples[-1].host_time - samples[0].host_time) / (len(samples) - 1)
        if abs(interval - period_s) <= 0.05 * period_s:
            break
    return interval


def test_paced_frames_arrive_at_the_set_rate_and_a_rate_change_takes_effect(simavr):
    arduino = simavr(realtime=True)
    clock = MonotonicClock()
    board = FsrBoard(arduino.path, clock=clock, banner_timeout_s=1.0)
    board.connect()
    assert board.banner is not None and board.banner.version == "1.1.0"
    assert arrival_interval(board, clock, 0.010) == pytest.approx(0.010, rel=0.05)  # 100 Hz
    samples = collect(board, clock, 0.2)
    steps = [b.board_time_us - a.board_time_us for a, b in itertools.pairwise(samples)]
    assert all(9_900 <= s <= 10_100 for s in steps)  # micros() deadlines, not loop timing

    assert board.set_rate(40) == 40.0
    collect(board, clock, 0.05)  # let the frames of the old rate go by
    assert arrival_interval(board, clock, 0.025) == pytest.approx(0.025, rel=0.05)
    assert board.ping() < 0.1
    assert board.stats.dropped == 0 and board.stats.corrupt == 0
    board.close()


def test_injected_millivolts_come_back_as_counts(simavr):
    arduino = simavr(realtime=False)  # free-running: assert on board time, not wall time
    for channel, mv in enumerate((1000, 2500, 4990, 3300)):
        arduino.set_mv(channel, mv)
    clock = MonotonicClock()
    board = FsrBoard(arduino.path, clock=clock, channels=4, banner_timeout_s=1.0)
    board.connect()
    samples = collect(board, clock, 0.2)
    last = samples[-1].raw
    for channel, mv in enumerate((1000, 2500, 4990, 3300)):
        assert abs(last[channel] - expected_counts(mv)) <= 1
    arduino.set_mv(1, 120)  # a change shows up in a later sample
    samples = collect(board, clock, 0.2)
    assert abs(samples[-1].raw[1] - expected_counts(120)) <= 1
    steps = {b.board_time_us - a.board_time_us for a, b in itertools.pairwise(samples)}
    assert min(steps) >= 9_900 and max(steps) <= 10_100
    board.close()


def test_refused_commands_are_reported_by_the_board(simavr):
    arduino = simavr(realtime=False)
    board = FsrBoard(arduino.path, clock=MonotonicClock(), threaded=False, banner_timeout_s=1.0)
    board.connect()
    with pytest.raises(DeviceError, match="refused.*rate"):
        board._request("R", 0, required=True)  # past the driver's own range check
    assert board.set_rate(200) == 200.0
    board.close()


COMMAND_SCRIPT = [b"V", b"R50", b"C4", b"V", b"X", b"R0", b"R201", b"S2", b"C5", b"P", b"S0", b"S1",
                  b"C3", b"R100", b"R" + b"9" * 20, b"K1001", b"K", b"K250", b"K0"]


def replies_to_script(port, wait_s: float) -> tuple[list, list[int]]:
    """Send each command, collect frames until its reply: (replies, channel counts seen)."""
    clock = MonotonicClock()
    decoder = codec.FrameDecoder()
    replies, widths = [], []
    for command in COMMAND_SCRIPT:
        port.write(command + b"\n")
        end = clock.now() + wait_s
        reply = None
        while reply is None and clock.now() < end:
            for frame in decoder.feed(port.read(port.in_waiting or 1)):
                if isinstance(frame, codec.Beacon):
                    continue  # between K250 and K0; their times are the next test's
                if isinstance(frame, codec.DataFrame):
                    widths.append(len(frame.raw))
                elif isinstance(frame, codec.Banner) and command != b"V":
                    continue  # the reset banner, whenever the port let it through
                elif reply is None:
                    reply = frame
        if isinstance(reply, codec.Reply) and reply.kind == "P":
            reply = codec.Reply("P", ("<t_us>", "<seq>"))  # times differ; the shape must not
        replies.append(reply)
    return replies, widths


def test_the_python_emulator_answers_commands_exactly_as_the_firmware_does(simavr):
    import serial

    from hardware.fsr.emulator import ConstantCounts
    from hardware.sim import registry
    from orchestrator.control.clock import VirtualClock

    arduino = simavr(realtime=False)
    with serial.Serial(arduino.path, 115200, timeout=0.05) as port:
        firmware, firmware_widths = replies_to_script(port, wait_s=1.0)
    clock = VirtualClock()
    registry.register("equivalence", registry.SimRig(clock, sensors=ConstantCounts((1, 2, 3, 4))))
    try:
        with serial.serial_for_url("fsrsim://equivalence", timeout=0) as port:
            clock.advance(0.05)
            emulated, _ = replies_to_script(port, wait_s=0.01)
    finally:
        registry.unregister("equivalence")
    assert None not in firmware
    assert firmware == emulated
    assert firmware[0] == codec.Banner("1.1.0", 100, 3)
    assert firmware[3] == codec.Banner("1.1.0", 50, 4)  # the banner tells the current settings
    assert 4 in firmware_widths and 3 in firmware_widths  # C4 / C3 changed the frames


def test_after_k500_the_firmware_sends_beacons_between_samples_on_an_idle_line(simavr):
    """Each beacon goes out once the last frame has left the transmit buffer, at least 2 ms
    after the last beacon, and only if it is through before the next sample is due."""
    import serial

    arduino = simavr(realtime=True)
    clock = MonotonicClock()
    with serial.Serial(arduino.path, 115200, timeout=0.05) as port:
        clock.sleep_until(clock.now() + 0.3)  # the reset and its banner
        port.write(b"K500\n")
        decoder = codec.FrameDecoder()
        frames: list = []
        end = clock.now() + 0.8
        while clock.now() < end:
            frames += decoder.feed(port.read(port.in_waiting or 1))
        port.write(b"K0\n")
        clock.sleep_until(clock.now() + 0.1)
        decoder.feed(port.read(port.in_waiting or 1))
        port.reset_input_buffer()
        clock.sleep_until(clock.now() + 0.2)
        after = decoder.feed(port.read(port.in_waiting or 1))
    assert codec.Reply("K", ("500",)) in frames
    timed = [f for f in frames if type(f) in (codec.DataFrame, codec.Beacon)]
    timed = timed[next(i for i, f in enumerate(timed) if type(f) is codec.Beacon) - 1:]
    samples = [f for f in timed if type(f) is codec.DataFrame]
    beacons = [f for f in timed if type(f) is codec.Beacon]
    assert len(samples) >= 50
    assert 2.5 * len(samples) <= len(beacons) <= 4 * len(samples)  # three between 100 Hz samples
    byte_us = 10e6 / 115200
    for prev, frame in itertools.pairwise(timed):
        if type(frame) is codec.Beacon:  # its line was idle: the last frame had been sent
            assert frame.t_us - prev.t_us >= (len(codec.encode(prev)) - 2) * byte_us
    for a, b in itertools.pairwise(beacons):
        assert b.t_us - a.t_us >= 2_000
    for beacon in beacons:
        following = next((s.t_us for s in samples if s.t_us > beacon.t_us), None)
        assert following is None or following - beacon.t_us > 1_700
    assert not any(type(f) is codec.Beacon for f in after)  # K0 stopped them
