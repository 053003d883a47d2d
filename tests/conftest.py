"""Shared fixtures: the firmware build, the simulated Arduino (simavr harness on a pty), the
emulated SoftHand and FSR board on ptys (``pty_rig``), the
hypothesis profiles of each HANDSHAKE_CI_SCALE, and the ``stall_guard`` mark
(tests/stall_guard.py)."""

from __future__ import annotations

import importlib.util
import os
import re
import selectors
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from orchestrator.control.clock import MonotonicClock
from tests.stall_guard import (  # noqa: F401  (hooks: pytest finds them by name here)
    pytest_configure,
    pytest_report_teststatus,
    pytest_runtest_protocol,
)

ROOT = Path(__file__).resolve().parent.parent

# -- hypothesis: one profile per HANDSHAKE_CI_SCALE ---------------------------------------------
# The long fuzz properties (codecs, protocol loader) take their size from the profile of the
# scale: ``full`` (unset, a developer's or release run), ``ci`` (.ci/run), ``quick`` (editing).
# Other property tests keep their own sizes. ``@FUZZ`` applies the loaded scale's profile.
FUZZ_EXAMPLES = {"full": 10_000, "ci": 1_000, "quick": 300}
SCALE = os.environ.get("HANDSHAKE_CI_SCALE") or "full"
if SCALE not in FUZZ_EXAMPLES:
    raise pytest.UsageError(f"HANDSHAKE_CI_SCALE={SCALE!r}: use one of {', '.join(FUZZ_EXAMPLES)}")
for _scale, _examples in FUZZ_EXAMPLES.items():
    settings.register_profile(
        f"fuzz-{_scale}", max_examples=_examples, deadline=None, database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile("ci", deadline=None, database=None, print_blob=True)
settings.register_profile("full", deadline=None)
settings.register_profile("quick", deadline=None)
settings.load_profile(SCALE)
FUZZ = settings.get_profile(f"fuzz-{SCALE}")


@pytest.fixture(autouse=True, scope="session")
def emulated_url_schemes() -> None:
    """Tests open qbsim://, fsrsim:// and fault:// ports directly, as the simulated rig does
    after registering them (importing the drivers registers nothing)."""
    from hardware import urls

    urls.register()


def load_firmware_build():
    """firmware/build.py as a module (firmware/ is not a Python package)."""
    spec = importlib.util.spec_from_file_location("firmware_build", ROOT / "firmware" / "build.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("firmware_build", module)
    spec.loader.exec_module(module)
    return module


def read_line_matching(stream, pattern: str, timeout_s: float) -> str:
    """Read a subprocess pipe until a line matches ``pattern``; fail after the timeout.

    Reads the file descriptor directly: a buffered readline() would hide lines from select().
    """
    clock = MonotonicClock()
    end = clock.now() + timeout_s
    fd = stream.fileno()
    buf = b""
    with selectors.DefaultSelector() as sel:
        sel.register(fd, selectors.EVENT_READ)
        while clock.now() < end:
            if not sel.select(timeout=end - clock.now()):
                break
            chunk = os.read(fd, 4096)
            if not chunk:
                break
            buf += chunk
            for line in buf.decode(errors="replace").splitlines():
                if re.fullmatch(pattern, line):
                    return line
    raise AssertionError(f"no line matching {pattern!r} within {timeout_s} s; got {buf!r}")


def sigkill_once_written(proc: subprocess.Popen, folder: Path, pattern: str, what: str,
                        min_bytes: int = 20_000, timeout_s: float = 60.0
                        ) -> tuple[Path, float]:
    """SIGKILL ``proc`` as soon as a file matching ``folder/pattern`` holds ``min_bytes``
    (well into that trial); return that file and the wall-clock time of the kill. Fails,
    naming ``what``, if it never does."""
    import signal
    import time

    try:
        deadline = time.monotonic() + timeout_s
        target = None
        while time.monotonic() < deadline and proc.poll() is None:
            found = sorted(folder.glob(pattern))
            if found and found[0].stat().st_size > min_bytes:
                target = found[0]
                break
            time.sleep(0.05)
        assert target is not None, f"the run never reached {what}"
        killed_at = time.time()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    return target, killed_at


def stop_process(proc: subprocess.Popen, timeout_s: float = 2.0) -> int:
    """SIGTERM, then SIGKILL if it lingers; return the exit code."""
    if proc.poll() is None:
        proc.terminate()
        try:
            return proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait()


@pytest.fixture(scope="session")
def avr_firmware() -> tuple[Path, Path]:
    """(fsr_board.elf, harness): built once per session; skips where the AVR tools are missing."""
    build = load_firmware_build()
    reason = build.missing_tools()
    if reason:
        pytest.skip(f"simavr firmware tests need the AVR toolchain: {reason}")
    return build.build_firmware(), build.build_harness()


class SimulatedArduino:
    """The real sketch in simavr; ``path`` is its UART's pty, ``set_mv`` drives the ADC pins."""

    def __init__(self, proc: subprocess.Popen, path: str) -> None:
        self.proc = proc
        self.path = path

    def set_mv(self, channel: int, millivolts: int) -> None:
        """Put ``millivolts`` on analog input ``channel`` from the next conversion on."""
        self.proc.stdin.write(f"{channel} {millivolts}\n")
        self.proc.stdin.flush()

    def boot_time(self, timeout_s: float = 5.0) -> float:
        """CLOCK_MONOTONIC seconds of the AVR's last reset (``--drift-ppm`` harnesses print
        it when the port opens)."""
        line = read_line_matching(self.proc.stdout, r"boot \d+\.\d+", timeout_s)
        return float(line.split()[1])

    def lag(self, timeout_s: float = 5.0) -> tuple[float, float]:
        """How the real-time simulation kept its paced clock since the reset: the most it fell
        behind (s), and the fraction of the time it was over 100 us behind."""
        self.proc.stdin.write("lag\n")
        self.proc.stdin.flush()
        line = read_line_matching(self.proc.stdout, r"lag \d+\.\d+ behind \d+\.\d+", timeout_s)
        fields = line.split()
        return float(fields[1]), float(fields[3])


@pytest.fixture
def simavr(avr_firmware) -> Iterator:
    """Factory: ``simavr(realtime=True)`` starts a harness; all are stopped at teardown."""
    elf, harness = avr_firmware
    started: list[subprocess.Popen] = []

    def start(realtime: bool = True, drift_ppm: float | None = None) -> SimulatedArduino:
        drift = [] if drift_ppm is None else ["--drift-ppm", str(drift_ppm)]
        args = [str(harness), *(["--realtime"] if realtime else []), *drift, str(elf)]
        proc = subprocess.Popen(
            args,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            env={**os.environ, "SIMAVR_UART_XTERM": "0"},
        )
        started.append(proc)
        return SimulatedArduino(proc, read_line_matching(proc.stdout, r"/dev/pts/\d+", 5.0))

    yield start
    for proc in started:
        stop_process(proc)


@pytest.fixture
def pty_rig(tmp_path: Path) -> Iterator[tuple[str, str, Path]]:
    """A SoftHand (with a wire tap) and an FSR board, each served on its own pty by
    ``handshake emulate``: (hand port, board port, wire tap file)."""
    from tests.terminal_drive import pty_emulators

    with pty_emulators(tmp_path) as ports:
        yield ports


def one_line(done: subprocess.CompletedProcess) -> str:
    """Our message is one line; a forced start's doctor findings (machine-dependent, e.g. the
    timer check on a loaded VM) come before it and end with the --force warning."""
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    if "warning: started with --force despite the problems above" in lines:
        lines = lines[lines.index("warning: started with --force despite the problems "
                                  "above") + 1:]
    assert len(lines) == 1, lines
    return lines[0]
