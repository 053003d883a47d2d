"""The real sketch in simavr on a clock of its own (200 ppm fast against the wall clock), read
by the real driver: the host's clock fit finds the drift, and the corrected sample times keep
one offset to the truth, the frame's fixed transmission time (docs/model.md, "One clock")."""

from __future__ import annotations

import statistics

import pytest

from hardware.fsr.driver import FsrBoard
from orchestrator.control.clock import MonotonicClock

pytestmark = [pytest.mark.avr, pytest.mark.stall_guard]

DRIFT_PPM = 200.0
FIT_S = 10.0
MAX_LAG_S = 0.1e-3  # the simulation kept its clock: never more than this behind it


def test_the_firmware_on_its_own_clock_is_fitted_within_10ppm_and_0_2ms(simavr):
    arduino = simavr(realtime=True, drift_ppm=DRIFT_PPM)
    clock = MonotonicClock()
    board = FsrBoard(arduino.path, clock=clock, banner_timeout_s=2.0, history=4096)
    board.connect()
    boot = arduino.boot_time() - clock._t0  # the AVR's cycle 0 on our clock (both MONOTONIC)
    start = clock.now()
    clock.sleep_until(start + FIT_S)
    fit = board.clock_fit
    board.drain()
    clock.sleep_until(start + FIT_S + 2.0)
    samples = board.drain()
    board.close()
    lag = arduino.lag()
    if lag > MAX_LAG_S:  # then its clock was not the one set, and the truth below is not it
        pytest.skip(f"simavr fell {lag * 1e3:.2f} ms behind the wall clock on this host (a "
                    f"busy machine): its clock was not {DRIFT_PPM:g} ppm fast, so there is no "
                    "truth to judge the fit by")
    assert fit is not None and abs(fit.drift_ppm - DRIFT_PPM) < 10.0, fit
    truth = [boot + s.board_time_us * 1e-6 / (1 + DRIFT_PPM * 1e-6) for s in samples]
    late = [s.t_sample - t for s, t in zip(samples, truth, strict=True)]
    # what one-way stamps cannot see: the time from micros() to the frame's last byte
    latency = statistics.median(late)
    print(f"simavr: drift {fit.drift_ppm:.1f} ppm (set {DRIFT_PPM:g}), jitter "
          f"{fit.jitter_ms:.3f} ms, fixed latency {latency * 1e3:.3f} ms, corrected times "
          f"within {max(abs(x - latency) for x in late) * 1e3:.3f} ms of truth + latency")
    assert len(samples) >= 150
    assert 0.0 < latency < 10e-3  # a frame takes a few ms at 115200 baud, never less than 0
    assert max(abs(x - latency) for x in late) < 0.2e-3
