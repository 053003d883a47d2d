"""The real sketch in simavr on a clock of its own (200 ppm fast against the wall clock), read
by the real driver, which asks it for time beacons: the host's clock fit finds the drift, and
the corrected sample times keep one offset to the truth, the beacons' fixed transmission time
(docs/model.md, "One clock")."""

from __future__ import annotations

import statistics

import pytest

from hardware.fsr.driver import FsrBoard
from orchestrator.control.clock import MonotonicClock

pytestmark = [pytest.mark.avr]

DRIFT_PPM = 200.0
FIT_S = 10.0
# The share of the time the simulation must be on its paced clock (within 0.1 ms). Measured:
# judged above it, every run held 10 ppm; below it, where simavr fell behind for hundreds of
# ms on a loaded host, its lateness is a floor that wanders, and the fit missed in 4 of 6.
MIN_ON_CLOCK = 0.75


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
    lag, behind = arduino.lag()
    print(f"simavr kept its clock {1 - behind:.1%} of the time (most behind {lag * 1e3:.2f} ms)")
    # Never ahead of its paced clock, simavr falls behind when a wake-up comes late on a busy
    # host and then catches up at its full speed (about twice real time here even under load):
    # those frames are only late, as a delayed frame is, and the truth below holds for the
    # others, which the fit rests on. Often behind, its lateness tilts the floor, and if it
    # cannot keep up at all its clock is not the one set: then there is nothing to judge.
    if 1.0 - behind < MIN_ON_CLOCK:
        pytest.skip(f"simavr was on its paced clock only {1 - behind:.0%} of the time on this "
                    f"host (at most {lag * 1e3:.1f} ms behind; {MIN_ON_CLOCK:.0%} needed): too "
                    f"seldom for its clock to be the {DRIFT_PPM:g} ppm fast one set")
    assert board.beacon_hz == 500 and fit is not None and fit.frames > 3 * FIT_S * 100
    assert abs(fit.drift_ppm - DRIFT_PPM) < 10.0, fit
    truth = [boot + s.board_time_us * 1e-6 / (1 + DRIFT_PPM * 1e-6) for s in samples]
    late = [s.t_sample - t for s, t in zip(samples, truth, strict=True)]
    # what one-way stamps cannot see: the time from a beacon's micros() to its first byte and
    # simavr's pty thread, which polls every 0.5 ms
    latency = statistics.median(late)
    print(f"simavr: drift {fit.drift_ppm:.1f} ppm (set {DRIFT_PPM:g}), jitter "
          f"{fit.jitter_ms:.3f} ms, fixed latency {latency * 1e3:.3f} ms, corrected times "
          f"within {max(abs(x - latency) for x in late) * 1e3:.3f} ms of truth + latency")
    assert len(samples) >= 150
    assert 0.0 < latency < 10e-3
    assert max(abs(x - latency) for x in late) < 0.2e-3
