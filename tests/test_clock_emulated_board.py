"""The board's clock found through the real driver: an emulated board whose clock runs 200 ppm
fast and whose frames arrive up to 3 ms late (docs/model.md, "One clock")."""

from __future__ import annotations

import statistics
import subprocess
import sys

import pytest

from hardware.fsr.driver import FsrBoard
from hardware.fsr.emulator import ConstantCounts
from hardware.sim import registry
from hardware.urls import register
from orchestrator.control.clock import MonotonicClock, VirtualClock
from tests.conftest import read_line_matching, stop_process

DRIFT_PPM = 200.0
USB_DELAY_MS = 3.0
FIT_S = 10.0  # the fit is judged after this long
JUDGED_S = 2.0  # ... on the frames of the next two seconds


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_fast_board_behind_usb_delays_is_on_the_host_clock_within_0_2ms_after_10s(seed):
    register()
    clock = VirtualClock(3.0)
    registry.register("drifting", registry.SimRig(clock, sensors=ConstantCounts((1, 2, 3))))
    try:
        board = FsrBoard(f"fsrsim://drifting?drift_ppm={DRIFT_PPM:g}"
                         f"&usb_delay_ms={USB_DELAY_MS:g}&seed={seed}", clock=clock)
        board.connect()
        emulator = board._serial.board  # the in-process port's board: it knows the truth
        start = clock.now()
        fit_after_10s = None
        while clock.now() < start + FIT_S + JUDGED_S:
            clock.sleep_until(emulator.next_frame_time())  # the host reads each frame at once
            board.poll()
            if clock.now() >= start + FIT_S and fit_after_10s is None:
                fit_after_10s = board.clock_fit
        samples = board.drain()
        board.close()
    finally:
        registry.unregister("drifting")
    judged = [s for s in samples if emulator.host_time_of(s.board_time_us) >= start + FIT_S]
    assert len(judged) >= 190
    errors = [abs(s.t_sample - emulator.host_time_of(s.board_time_us)) for s in judged]
    delays = [s.host_time - emulator.host_time_of(s.board_time_us) for s in judged]
    assert max(delays) > 2e-3  # the delays were there to be removed
    assert max(errors) < 0.2e-3, f"worst corrected time {max(errors) * 1e3:.3f} ms off"
    assert fit_after_10s is not None
    assert abs(fit_after_10s.drift_ppm - DRIFT_PPM) < 10.0
    assert fit_after_10s.jitter_ms == pytest.approx(USB_DELAY_MS / 12 ** 0.5, rel=0.2)


@pytest.mark.xfail(strict=False, reason="known open gap: over a pty on the wall clock the "
                   "host's scheduling-latency floor can shift by 0.3-0.7 ms within the 10 s "
                   "window, which one-way stamps cannot tell from drift; the fit then misses "
                   "10 ppm (seen at load 1 and above). The in-process test above holds the "
                   "bound; this one reports how the real path does")
@pytest.mark.stall_guard
def test_handshake_emulate_fsr_board_with_a_fast_clock_is_fitted_over_its_pty():
    """The emulator in a process of its own, on the wall clock; the test cannot see its boot
    time, so it judges the drift and that the corrected times keep one offset to the truth."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "emulate", "fsr-board", "--drift-ppm",
         f"{DRIFT_PPM:g}", "--usb-delay-ms", f"{USB_DELAY_MS:g}", "--seed", "7"],
        stdout=subprocess.PIPE, text=True)
    try:
        path = read_line_matching(proc.stdout, r"/dev/pts/\d+", 10.0)
        clock = MonotonicClock()
        board = FsrBoard(path, clock=clock, history=4096)
        board.connect()
        start = clock.now()
        clock.sleep_until(start + FIT_S)
        fit = board.clock_fit
        board.drain()
        clock.sleep_until(start + FIT_S + JUDGED_S)
        samples = board.drain()
        board.close()
    finally:
        stop_process(proc)
    assert fit is not None and abs(fit.drift_ppm - DRIFT_PPM) < 10.0, fit
    # truth: t = boot + board time / (1 + 200 ppm); boot is the one unknown
    offsets = [s.t_sample - s.board_time_us * 1e-6 / (1 + DRIFT_PPM * 1e-6) for s in samples]
    middle = statistics.median(offsets)
    print(f"pty emulator: drift {fit.drift_ppm:.1f} ppm (set {DRIFT_PPM:g}), jitter "
          f"{fit.jitter_ms:.3f} ms, corrected times within "
          f"{max(abs(o - middle) for o in offsets) * 1e3:.3f} ms of one offset to the truth")
    assert len(samples) >= 150
    assert max(abs(o - middle) for o in offsets) < 0.2e-3
    assert all(s.t_sample <= s.host_time + 1e-9 for s in samples)  # never after it arrived
