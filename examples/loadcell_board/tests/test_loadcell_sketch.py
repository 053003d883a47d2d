"""The sketch: built with avr-gcc for the Uno's ATmega328P (skipped, saying why, where the
compiler is missing) and, inside the handshake checkout, run in simavr through the checkout's
harness (firmware/sim/harness.c): its banner, its answer to V and, with no HX711 on the pins,
its fault frame once a second all decode with this package's codec and driver."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import serial
from handshake_loadcell_board import codec
from handshake_loadcell_board.driver import LoadCellBoard
from handshake_loadcell_board.wall_clock import WallClock

from orchestrator.api import DeviceError

pytestmark = pytest.mark.avr

PACKAGE = Path(__file__).resolve().parent.parent
SKETCH = PACKAGE / "firmware" / "loadcell_board" / "loadcell_board.c"
CHECKOUT_BUILD = PACKAGE.parent.parent / "firmware" / "build.py"
FLAGS = ["-mmcu=atmega328p", "-DF_CPU=16000000UL", "-Os", "-Wall", "-Wextra", "-Werror"]


def compile_sketch(out: Path, *defines: str) -> Path:
    if shutil.which("avr-gcc") is None:
        pytest.skip("the sketch needs avr-gcc to build (apt: gcc-avr avr-libc)")
    elf = out / "loadcell_board.elf"
    done = subprocess.run(["avr-gcc", *FLAGS, *defines, "-o", str(elf), str(SKETCH)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return elf


def test_the_sketch_builds_for_the_uno_without_a_warning_and_fits(tmp_path: Path) -> None:
    elf = compile_sketch(tmp_path)
    size = subprocess.run(["avr-size", "-A", str(elf)], capture_output=True, text=True)
    text = next(int(line.split()[1]) for line in size.stdout.splitlines()
                if line.startswith(".text"))
    assert text < 32 * 1024 - 512  # the flash, less the Optiboot bootloader


def test_the_sketch_builds_for_a_10_hz_board_and_another_cell(tmp_path: Path) -> None:
    compile_sketch(tmp_path, "-DRATE_HZ=10", "-DZERO_COUNTS=-8123L", "-DCOUNTS_PER_N=4280L")


@pytest.fixture
def simulated_uno(tmp_path: Path) -> Iterator[str]:
    elf = compile_sketch(tmp_path)
    if not CHECKOUT_BUILD.is_file():
        pytest.skip("running the sketch needs the handshake checkout's simavr harness")
    spec = importlib.util.spec_from_file_location("handshake_firmware_build", CHECKOUT_BUILD)
    assert spec is not None and spec.loader is not None
    build = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build)
    reason = build.missing_tools()
    if reason:
        pytest.skip(f"simavr: {reason}")
    proc = subprocess.Popen([str(build.build_harness()), "--realtime", str(elf)],
                            stdout=subprocess.PIPE, stdin=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    try:
        path = ""
        while not path.startswith("/dev/"):
            line = proc.stdout.readline()
            assert line, "the harness ended before naming its pty"
            path = line.strip()
        yield path
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_in_simavr_the_sketch_greets_answers_v_and_reports_the_missing_amplifier(
        simulated_uno: str) -> None:
    port = serial.Serial(simulated_uno, 115200, timeout=0.05)
    banner = codec.Banner("1.0.0", 80, 128)
    fault = codec.BoardFault(codec.ERROR_NO_AMPLIFIER)
    decoder = codec.FrameDecoder()
    frames: list[codec.Frame] = []
    asked_at: int | None = None
    # simavr paces itself to the wall clock but falls behind it on a busy host: wait for what
    # is expected rather than for a fixed time
    end = time.monotonic() + 15.0
    while time.monotonic() < end and not (
            asked_at is not None and banner in frames[asked_at:] and fault in frames):
        frames += decoder.feed(port.read(256))
        if frames and asked_at is None:
            port.write(codec.COMMAND_BANNER)
            asked_at = len(frames)
    port.close()
    assert frames[:1] == [banner], frames  # the greeting at reset
    assert asked_at is not None and banner in frames[asked_at:], frames  # the answer to V
    assert fault in frames  # DT pulled up: the amplifier never signals a sample
    assert not any(isinstance(f, codec.Sample) for f in frames)
    assert decoder.corrupt == 0


def test_in_simavr_the_driver_meets_the_sketch_and_names_the_wiring(simulated_uno: str) -> None:
    board = LoadCellBoard(simulated_uno, clock=WallClock(), threaded=False)
    board.connect()
    assert board.banner == codec.Banner("1.0.0", 80, 128)
    end = time.monotonic() + 15.0  # the fault comes after a simulated second (see above)
    with pytest.raises(DeviceError, match="DT, SCK"):
        while time.monotonic() < end:
            board.poll()
            time.sleep(0.01)
    board.close()
