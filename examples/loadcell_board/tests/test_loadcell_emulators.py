"""The emulators: the board's behaviour on a clock (rate, board time, the HX711's noise, the
banner), reached in process through loadcellsim:// and in a process of its own on a pty."""

from __future__ import annotations

import math
import signal
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest
import serial
from conftest import VirtualClock, wait_frames
from handshake_loadcell_board import codec
from handshake_loadcell_board.emulator import LoadCellEmulator
from handshake_loadcell_board.kind import KIND
from handshake_loadcell_board.wall_clock import WallClock

from orchestrator.api import DeviceError


def frames_of(board: LoadCellEmulator) -> list[codec.Frame]:
    decoder = codec.FrameDecoder()
    frames = decoder.feed(board.read(1 << 20))
    assert decoder.corrupt == 0
    return frames


def test_the_board_sends_its_banner_then_80_samples_a_second_on_its_own_time() -> None:
    clock = VirtualClock()
    board = LoadCellEmulator(lambda t: 2.0, clock, 80, noise_mn=0)
    clock.sleep_until(clock.now() + 1.0)
    frames = frames_of(board)
    assert frames[0] == codec.Banner("1.0.0", 80, 128)
    samples = [f for f in frames if isinstance(f, codec.Sample)]
    assert len(samples) == 80
    assert [s.t_us for s in samples[:3]] == [12_500, 25_000, 37_500]
    assert [s.seq for s in samples] == list(range(80))
    assert {s.force_mn for s in samples} == {2000}


def test_it_converts_the_force_at_each_samples_time_with_the_hx711s_noise() -> None:
    clock = VirtualClock(0.0)
    board = LoadCellEmulator(lambda t: 5.0 + math.sin(t), clock, 80, seed=3)
    samples = []
    for _ in range(40):  # read as the driver does, well within the board's backlog
        clock.sleep_until(clock.now() + 0.5)
        samples += [f for f in frames_of(board) if isinstance(f, codec.Sample)]
    assert len(samples) == 1600
    errors = [s.force_mn - 1e3 * (5.0 + math.sin(s.t_us * 1e-6)) for s in samples]
    assert abs(statistics.fmean(errors)) < 0.5
    assert statistics.stdev(errors) == pytest.approx(4.4, rel=0.1)  # ~4.4 mN rms at 80 Hz


def test_the_same_seed_gives_the_same_bytes_and_a_reset_starts_again() -> None:
    def run() -> bytes:
        clock = VirtualClock(0.0)
        board = LoadCellEmulator(lambda t: 1.0, clock, 10, seed=7)
        clock.sleep_until(1.0)
        return board.read(1 << 16)

    first = run()
    assert first == run() and len(first) == 12 + 10 * 15
    clock = VirtualClock(0.0)
    board = LoadCellEmulator(lambda t: 1.0, clock, 10)
    clock.sleep_until(5.0)
    board.read(1 << 16)
    board.reset()
    clock.sleep_until(5.1)
    frames = frames_of(board)
    assert isinstance(frames[0], codec.Banner)
    assert isinstance(frames[1], codec.Sample) and frames[1][:2] == (0, 100_000)


def test_a_reader_that_falls_behind_loses_the_oldest_samples_as_numbered_gaps() -> None:
    clock = VirtualClock(0.0)
    board = LoadCellEmulator(lambda t: 0.0, clock, 80, max_backlog_s=1.0)
    clock.sleep_until(10.0)
    samples = [f for f in frames_of(board) if isinstance(f, codec.Sample)]
    # the last second is kept: seq n is taken at (n + 1) * 12.5 ms, so 0..719 never leave
    assert len(samples) == 80 and samples[0].seq == 720


def test_a_drifting_board_clock_runs_fast_by_its_ppm() -> None:
    clock = VirtualClock(0.0)
    board = LoadCellEmulator(lambda t: 0.0, clock, 80, noise_mn=0, drift_ppm=200)
    clock.sleep_until(10.0)
    last = [f for f in frames_of(board) if isinstance(f, codec.Sample)][-1]
    assert board.host_time_of(last.t_us) == pytest.approx(last.t_us * 1e-6 / 1.0002)
    assert last.seq + 1 == 800 + 0  # 10.002 board seconds: the 801st is not due yet


def test_the_banner_request_is_answered_and_other_lines_are_ignored() -> None:
    clock = VirtualClock()
    board = LoadCellEmulator(lambda t: 0.0, clock, 80)
    board.read(1 << 16)
    board.write(b"X\nV\n")
    assert frames_of(board) == [codec.Banner("1.0.0", 80, 128)]


def test_the_in_process_port_serves_the_driver() -> None:
    KIND.emulator.register()
    sensor = KIND.open("loadcellsim://?force_n=3.5&noise_mn=0", WallClock(), {})
    sensor.connect()
    wait_frames(sensor, 5)
    sample = sensor.latest()
    assert sample is not None and sample.raw == (3500,)
    sensor.close()


def test_a_wrong_in_process_url_says_its_shape() -> None:
    KIND.emulator.register()
    with pytest.raises(serial.SerialException, match="expected loadcellsim://"):
        serial.serial_for_url("loadcellsim://?rate=20")
    with pytest.raises(serial.SerialException, match="unknown option"):
        serial.serial_for_url("loadcellsim://?colour=red")


@pytest.fixture
def emulate() -> Iterator[list[subprocess.Popen[str]]]:
    procs: list[subprocess.Popen[str]] = []
    yield procs
    for p in procs:
        if p.poll() is None:
            p.kill()
            p.wait()


def start(procs: list[subprocess.Popen[str]], *args: str) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen([sys.executable, "-m", *KIND.emulator.command, *args],
                            stdout=subprocess.PIPE, text=True)
    procs.append(proc)
    assert proc.stdout is not None
    return proc, proc.stdout.readline().strip()


def test_the_own_process_emulator_prints_its_pty_and_serves_the_driver_there(
        emulate: list[subprocess.Popen[str]]) -> None:
    proc, path = start(emulate, "--force-n", "1.5", "--noise-mn", "0")
    assert path.startswith("/dev/")
    sensor = KIND.open(path, WallClock(), {"banner_timeout_s": 0.5})
    for _ in range(2):  # each open resets the board: a fresh banner, numbers from 0
        time.sleep(0.1)  # a pty shows no DTR: the emulator sees the reopen by the hang-up
        sensor.connect()
        wait_frames(sensor, 8)
        sample = sensor.latest()
        assert sample is not None and sample.raw == (1500,) and sample.seq < 40
        sensor.close()
    sensor.connect()  # at once: no reset seen, the driver asks for the banner instead
    assert sensor.banner is not None
    sensor.close()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=5) == 0


def test_the_own_process_emulator_without_amplifier_ends_in_the_wiring_error(
        emulate: list[subprocess.Popen[str]]) -> None:
    _, path = start(emulate, "--no-amplifier")
    sensor = KIND.open(path, WallClock(), {})
    sensor.connect()
    with pytest.raises(DeviceError, match="HX711"):
        for _ in range(300):
            sensor.poll()
            time.sleep(0.01)
    sensor.close()


def test_a_bad_emulator_argument_is_one_line_and_exit_2() -> None:
    done = subprocess.run([sys.executable, "-m", *KIND.emulator.command, "--rate", "20"],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 2 and "invalid choice" in done.stderr
