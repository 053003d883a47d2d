"""The clock fit's maths (hardware/clock_fit.py) on frames made up here, where the truth is
known exactly: a board clock that runs fast or slow, frames that arrive late by random delays."""

from __future__ import annotations

import random

import pytest

from hardware.clock_fit import ClockSync, envelope_line

BOOT_S = 5.0  # host time of the board's time zero


def run(sync: ClockSync, seconds: float, drift_ppm: float, delay_s: float, seed: int,
        rate_hz: float = 100.0, start_s: float = 0.0) -> list[tuple[float, float]]:
    """Feed ``seconds`` of frames; (true sample time, fitted sample time) of each."""
    rng = random.Random(seed)
    out = []
    for k in range(round(start_s * rate_hz), round((start_s + seconds) * rate_hz) + 1):
        board_s = k / rate_hz
        truth = BOOT_S + board_s / (1 + drift_ppm * 1e-6)
        out.append((truth, sync.add(board_s, truth + rng.uniform(0.0, delay_s))))
    return out


@pytest.mark.parametrize("seed", range(40))
def test_a_board_200ppm_fast_behind_3ms_of_usb_delay_is_found_within_10_s(seed):
    sync = ClockSync()
    times = run(sync, 10.0, drift_ppm=200.0, delay_s=3e-3, seed=seed)
    fit = sync.fit  # after 10 s
    assert fit is not None and abs(fit.drift_ppm - 200.0) < 10.0
    assert fit.host_time(10.0) == pytest.approx(times[-1][0], abs=0.2e-3)
    times = run(sync, 5.0, drift_ppm=200.0, delay_s=3e-3, seed=seed + 100, start_s=10.01)
    assert max(abs(fitted - truth) for truth, fitted in times) < 0.2e-3


def test_the_jitter_is_the_spread_of_the_delays_above_the_line():
    sync = ClockSync()
    run(sync, 20.0, drift_ppm=-150.0, delay_s=3e-3, seed=1)
    fit = sync.fit
    assert fit is not None
    assert fit.jitter_ms == pytest.approx(3.0 / 12 ** 0.5, rel=0.1)  # uniform 0..3 ms
    assert fit.drift_ppm == pytest.approx(-150.0, abs=10.0)
    assert 0.0 < fit.offset_uncertainty_ms < 0.2 and 0.0 < fit.drift_uncertainty_ppm < 10.0


def test_late_frames_never_pull_the_line_up():
    sync = ClockSync()
    run(sync, 10.0, drift_ppm=50.0, delay_s=0.0, seed=0)
    before = sync.fit
    rng = random.Random(3)
    for k in range(1001, 2001):  # ten more seconds, every frame 5..50 ms late
        board_s = k / 100
        sync.add(board_s, BOOT_S + board_s / (1 + 50e-6) + rng.uniform(5e-3, 50e-3))
    after = sync.fit
    assert before is not None and after is not None
    assert after.host_time(20.0) == pytest.approx(BOOT_S + 20.0 / (1 + 50e-6), abs=1e-6)
    assert after.drift_ppm == pytest.approx(50.0, abs=0.1)


def test_a_delay_every_frame_has_stays_in_the_offset():
    """One-way stamps cannot tell a fixed transmission time from an offset."""
    sync = ClockSync()
    times = run(sync, 5.0, drift_ppm=0.0, delay_s=0.0, seed=0)
    shifted = ClockSync()
    for truth, _ in times:
        shifted.add(truth - BOOT_S, truth + 4e-3)
    a, b = sync.fit, shifted.fit
    assert a is not None and b is not None
    assert b.offset_s - a.offset_s == pytest.approx(4e-3, abs=1e-9)
    assert b.drift_ppm == pytest.approx(0.0, abs=1e-3)


def test_the_window_slides_so_a_drift_that_changes_is_followed():
    sync = ClockSync(window_s=10.0)
    rng = random.Random(5)
    host = BOOT_S
    for k in range(1, 4001):  # 20 s at 0 ppm, then 20 s at 300 ppm (the board warmed up)
        ppm = 0.0 if k <= 2000 else 300.0
        host += 0.01 / (1 + ppm * 1e-6)
        sync.add(k / 100, host + rng.uniform(0.0, 2e-3))
    fit = sync.fit
    assert fit is not None and fit.drift_ppm == pytest.approx(300.0, abs=10.0)
    assert fit.window_s <= 10.0


def test_reset_forgets_the_old_clock():
    sync = ClockSync()
    run(sync, 3.0, drift_ppm=0.0, delay_s=1e-3, seed=0)
    sync.reset()
    assert sync.fit is None and sync.frames == 0
    first = sync.add(0.0, 100.0)  # the board restarted at host time 100 s
    assert first == 100.0 and sync.fit is not None and sync.fit.offset_s == 100.0


def test_envelope_line_takes_the_hull_edge_over_the_mean():
    points = [(0.0, 1.0), (1.0, 0.5), (2.0, 1.5), (3.0, 1.0), (4.0, 3.0)]
    line = envelope_line(points)
    assert line is not None
    assert all(h >= line.at(b) - 1e-12 for b, h in points)
    # the mean b is 2.0: the edge from (1, 0.5) to (3, 1.0)
    assert (line.s, line.a) == pytest.approx((0.25, 0.25))
    assert envelope_line([]) is None


def test_bad_window_settings_are_refused():
    with pytest.raises(ValueError, match="window_s"):
        ClockSync(window_s=0.5, block_s=0.25)


def test_the_worked_example_in_docs_model_md_runs_as_written():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "model.md").read_text()
    section = text.split("## One clock", 1)[1]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    scope: dict = {}
    exec(compile(code, "docs/model.md", "exec"), scope)  # noqa: S102 - the doc's own example
    fit = scope["fit"]
    assert fit.drift_ppm == pytest.approx(198.8, abs=0.05)
    assert fit.jitter_ms == pytest.approx(0.87, abs=0.005)
    assert fit.offset_s == pytest.approx(5.000006, abs=1e-6)


def test_the_stated_drift_uncertainty_covers_the_error_on_a_floor_with_a_wake_up_scatter():
    """A host path's floor is not sharp: over 5 s of frames with a scatter of wake-ups under
    their USB delay, the stated uncertainty covers the drift's error twice in every run and
    is never under half of it (the halves' disagreement alone was, 11 times under, when
    they happened to agree), without growing far past it."""
    import random
    import statistics

    errors, stated = [], []
    for seed in range(40):
        rng, sync = random.Random(seed), ClockSync()
        for k in range(2500):
            board_s = k / 500
            truth = 1.0 + board_s / (1 + 200e-6)
            delay = rng.uniform(0, 3e-3) + abs(rng.gauss(0, 60e-6))
            sync.add(board_s, truth + delay)
        fit = sync.fit
        assert fit is not None
        errors.append(abs(fit.drift_ppm - 200.0))
        stated.append(fit.drift_uncertainty_ppm)
    assert all(e <= 2 * u for e, u in zip(errors, stated, strict=True))
    assert all(u >= 0.5 * e for e, u in zip(errors, stated, strict=True))
    assert statistics.median(stated) < 5 * statistics.median(errors)
