"""The board's clock found through the real driver: an emulated board whose clock runs 200 ppm
fast and whose frames arrive up to 3 ms late (docs/model.md, "One clock")."""

from __future__ import annotations

import statistics
import subprocess
import sys

import pytest

from hardware.fsr import codec
from hardware.fsr.driver import BEACON_HZ, FsrBoard
from hardware.fsr.emulator import ConstantCounts, FsrBoardEmulator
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


def test_handshake_emulate_fsr_board_fast_is_fitted_within_10ppm_and_0_2ms_over_its_pty():
    """The emulator in a process of its own, on the wall clock, through a real pty: the truth
    is the emulator's own (it prints the CLOCK_MONOTONIC time of its board time 0 at reset)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "emulate", "fsr-board", "--drift-ppm",
         f"{DRIFT_PPM:g}", "--usb-delay-ms", f"{USB_DELAY_MS:g}", "--seed", "7"],
        stdout=subprocess.PIPE, text=True)
    try:
        path = read_line_matching(proc.stdout, r"/dev/pts/\d+", 10.0)
        clock = MonotonicClock()
        board = FsrBoard(path, clock=clock, history=4096)
        board.connect()
        boot_line = read_line_matching(proc.stdout, r"boot \d+\.\d+", 5.0)
        boot = float(boot_line.split()[1]) - clock._t0  # both clocks are CLOCK_MONOTONIC
        start = clock.now()
        clock.sleep_until(start + FIT_S)
        fit = board.clock_fit
        board.drain()
        clock.sleep_until(start + FIT_S + JUDGED_S)
        samples = board.drain()
        board.close()
    finally:
        stop_process(proc)
    errors = [s.t_sample - (boot + s.board_time_us * 1e-6 / (1 + DRIFT_PPM * 1e-6))
              for s in samples]
    delays = [s.host_time - (boot + s.board_time_us * 1e-6 / (1 + DRIFT_PPM * 1e-6))
              for s in samples]
    print(f"pty emulator: drift {fit.drift_ppm if fit else float('nan'):.2f} ppm (set "
          f"{DRIFT_PPM:g}), corrected times {min(errors) * 1e3:+.3f}..{max(errors) * 1e3:+.3f} "
          f"ms from the truth (arrivals {min(delays) * 1e3:.3f}..{max(delays) * 1e3:.3f} ms "
          f"late), jitter {fit.jitter_ms if fit else float('nan'):.3f} ms")
    assert fit is not None
    assert len(samples) >= 150
    assert max(delays) > 2e-3  # the delays were there to be removed
    # what one-way stamps cannot see: the path's fixed latency (pty, wake-ups), the same for
    # every frame; around it, every corrected time is within 0.2 ms of the truth
    latency = statistics.median(errors)
    assert 0.0 <= latency < 0.5e-3
    assert max(abs(e - latency) for e in errors) < 0.2e-3
    assert all(s.t_sample <= s.host_time + 1e-9 for s in samples)  # never after it arrived
    # the fit rests on the time beacons the driver asked for, four between samples
    assert board.beacon_hz == BEACON_HZ and fit.frames > 3 * FIT_S * 100
    assert abs(fit.drift_ppm - DRIFT_PPM) < 10.0, fit


@pytest.mark.parametrize("stamp_on_send", [False, True])
def test_an_emulator_handing_frames_over_late_stamps_them_when_sent_only_if_asked(stamp_on_send):
    """A board reads micros() right before its UART sends: an emulator in a process of its own
    that is scheduled 5 ms late says its frames left 5 ms later, so each still arrives within
    its USB delay of its stamp; in process (the host's own lateness) the stamps stay."""
    clock = VirtualClock(1.0)
    board = FsrBoardEmulator(ConstantCounts((1, 2, 3)), clock, 100, 3, drift_ppm=DRIFT_PPM,
                             usb_delay_s=USB_DELAY_MS / 1e3, seed=4, wire_baud=115200,
                             stamp_on_send=stamp_on_send)
    board.reset()
    decoder = codec.FrameDecoder()
    decoder.feed(board.read(4096))  # the banner
    frames, delays = [], []
    for k in range(1, 40):
        clock.sleep_until(1.0 + k * 0.05)  # handed over every 50 ms: up to 5 frames late
        new = [f for f in decoder.feed(board.read(4096)) if type(f) is codec.DataFrame]
        for f in new:  # from its stamp to its last byte's arrival, less its time on the wire
            wire = len(codec.encode_data(f.seq, f.t_us, f.raw)) * 10 / 115200
            delays.append(clock.now() - board.host_time_of(f.t_us) - wire)
        frames += new
    assert [f.seq for f in frames] == list(range(len(frames)))
    assert min(delays) >= -1e-6  # never stamped after it left
    if stamp_on_send:  # each arrives within its USB delay of its stamp
        assert max(delays) <= USB_DELAY_MS / 1e3 + 1e-6
    else:
        assert max(delays) > 0.04
    stamps = [f.t_us for f in frames]
    assert stamps == sorted(set(stamps))
    on_time = [f.seq * 10_000 for f in frames]
    if stamp_on_send:
        assert all(s >= t for s, t in zip(stamps, on_time, strict=True))
        assert statistics.mean(s - t for s, t in zip(stamps, on_time, strict=True)) > 15_000
    else:
        assert stamps == on_time
