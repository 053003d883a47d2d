"""The emulated-port schemes exist only once registered, and registering is explicit.

Each check runs in a fresh interpreter: the test session itself registers the schemes
(tests/conftest.py), which would hide an import that quietly registers them.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run_fresh(code: str) -> str:
    """Run ``code`` in a new interpreter with this checkout first on the path; its stdout."""
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True, text=True, timeout=60, cwd=ROOT,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_importing_drivers_emulators_and_the_simulation_registers_no_scheme():
    out = run_fresh("""
        import serial
        before = list(serial.protocol_handler_packages)
        import hardware.qb.driver, hardware.fsr.driver, hardware.qb.emulator
        import hardware.fsr.emulator, hardware.sim.registry, hardware.sim.world, hardware.urls
        import hardware.urls.protocol_qbsim, hardware.urls.protocol_fsrsim
        import hardware.urls.protocol_fault
        print(serial.protocol_handler_packages == before)
    """)
    assert out == "True"


def test_fsr_board_alone_opens_fsrsim_once_the_schemes_are_registered():
    out = run_fresh("""
        from hardware.base import DeviceError
        from hardware.fsr.driver import FsrBoard
        from hardware.fsr.emulator import ConstantCounts
        from hardware.sim import registry
        from hardware import urls
        from orchestrator.control.clock import VirtualClock

        clock = VirtualClock()
        registry.register("alone", registry.SimRig(clock, sensors=ConstantCounts((1, 2, 3))))
        try:
            FsrBoard("fsrsim://alone", clock=clock).connect()
        except DeviceError as exc:
            print("refused:", "fsrsim" in str(exc))
        urls.register()
        urls.register()  # idempotent
        board = FsrBoard("fsrsim://alone", clock=clock, rate_hz=50)
        board.connect()
        for _ in range(10):
            clock.advance(0.02)
            board.poll()
        print("raw:", board.latest().raw, urls.registered())
        board.close()
    """)
    assert out.splitlines() == ["refused: True", "raw: (1, 2, 3) True"]


def test_unregister_forgets_the_schemes():
    out = run_fresh("""
        import serial
        from hardware import urls
        urls.register()
        urls.unregister()
        try:
            serial.serial_for_url("qbsim://")
        except (serial.SerialException, ValueError) as exc:
            print("unknown:", "qbsim" in str(exc))
    """)
    assert out == "unknown: True"
