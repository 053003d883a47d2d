"""The safety envelope: clamp, rate limit, every trip, the latch, and properties over any input."""

from __future__ import annotations

import math
import threading

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hardware.base import HandLimits
from orchestrator.control.force_map import ForceMap
from orchestrator.control.modes import Command, TickInputs
from orchestrator.control.safety import SafetyEnvelope, SafetyLimits


def _inp(t=0.0, F_h=0.0, current_ma=0, fsr=(0.0, 0.0, 0.0), F_h_delayed=0.0):
    return TickInputs(t, None, fsr, F_h, F_h_delayed, False, 0, current_ma)


def _env(**kw):
    return SafetyEnvelope(SafetyLimits(**kw), HandLimits(0, 19000))


def _settle(env, q, t0=0.0):
    """Drive the rate limiter until it reaches q."""
    t = t0
    out = 0
    for _ in range(1000):
        out = env.command(Command(q), t)
        t += 0.01
        if out >= int(min(q, env.upper)):
            break
    return out, t


def test_clamps_to_device_protocol_and_participant_ceiling():
    env = SafetyEnvelope(SafetyLimits(q_max=19000), HandLimits(0, 16000))
    assert _settle(env, 50000)[0] == 16000  # the device's own limit wins
    env = _env(q_max=15000)
    assert _settle(env, 50000)[0] == 15000
    assert env.command(Command(-300), 99.0) == 0
    env = _env(f_max_n=40.0)
    fm = ForceMap()
    env.set_participant(9000, fm)
    assert env.upper == pytest.approx(9000 + fm.ticks(40.0))
    assert _settle(env, 19000)[0] == int(9000 + fm.ticks(40.0))
    env.set_participant(None, None)
    assert env.upper == 19000


def test_rate_limits_closing_but_never_opening():
    env = _env(rate_limit_ticks_per_s=10000)
    assert env.command(Command(19000), 0.0) == 0  # a run starts open
    assert env.command(Command(19000), 0.01) == 100
    assert env.command(Command(19000), 0.02) == 200
    assert env.command(Command(19000), 0.12) == 1200
    assert env.command(Command(0), 0.13) == 0  # opening is immediate


def test_trips_on_force_current_and_heartbeat():
    env = _env(f_h_trip_n=80.0)
    assert env.check(_inp(F_h=79.9), 0.0) is None
    trip = env.check(_inp(t=1.0, F_h=80.5), 0.0)
    assert trip and trip.source == "safety" and "F_h 80.5 N" in trip.reason and trip.t == 1.0
    env = _env(current_trip_ma=740)
    assert env.check(_inp(current_ma=740), 0.0) is None
    assert "current 741 mA" in env.check(_inp(current_ma=741), 0.0).reason
    env = _env(sensor_watchdog_s=0.1)
    assert env.check(_inp(), 0.1) is None
    assert "heartbeat 150 ms" in env.check(_inp(), 0.15).reason


def test_watchdog_counts_from_arming_before_the_first_frame():
    env = _env(sensor_watchdog_s=0.1)
    assert env.check(_inp(t=5.0), math.inf) is None
    assert env.check(_inp(t=5.05), math.inf) is None
    assert env.check(_inp(t=5.2), math.inf) is not None


def test_trip_latches_first_wins_and_commands_zero_until_reset():
    env = _env()
    _settle(env, 5000)
    first = env.trip("operator pressed x", "operator", 3.0)
    env.trip("later", "safety", 4.0)
    assert env.tripped is first and env.check(_inp(), 0.0) is first
    assert env.command(Command(5000), 5.0) == 0
    env.reset()
    assert env.tripped is None and env.command(Command(5000), 6.0) == 0  # restarts from open
    with pytest.raises(ValueError):
        env.trip("x", "cosmic rays", 0.0)


def test_trip_is_safe_from_many_threads():
    env = _env()
    barrier = threading.Barrier(8)

    def hit(i):
        barrier.wait()
        env.trip(f"t{i}", "operator", float(i))

    threads = [threading.Thread(target=hit, args=(i,)) for i in range(8)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert env.tripped is not None and env.tripped.reason == f"t{int(env.tripped.t)}"


any_float = st.floats(allow_nan=True, allow_infinity=True)


@given(
    st.lists(st.tuples(any_float, st.one_of(st.none(), any_float)), max_size=60),
    st.floats(min_value=0, max_value=15000),
    st.floats(min_value=100, max_value=1e6),
)
def test_no_command_ever_leaves_the_limits(cmds, q0, rate):
    limits = SafetyLimits(q_max=18000, rate_limit_ticks_per_s=rate)
    env = SafetyEnvelope(limits, HandLimits(0, 17000))
    env.set_participant(q0, ForceMap())
    last, t = 0, 0.0
    for q, F_r in cmds:
        t += 0.01
        out = env.command(Command(q, F_r), t)
        assert isinstance(out, int)
        assert 0 <= out <= min(17000, 18000, q0 + ForceMap().ticks(40.0))
        assert out - last <= rate * 0.01 + 1  # + one tick of integer quantisation
        bad = not math.isfinite(q) or (F_r is not None and not math.isfinite(F_r))
        if bad or env.tripped:
            assert out == 0 and env.tripped is not None
        last = out


@given(st.sampled_from([math.nan, math.inf, -math.inf]), st.integers(0, 4))
def test_non_finite_force_trips_and_never_reaches_the_hand(bad, where):
    vals = [10.0, 10.0, 5.0, 5.0, 0.0]
    vals[where] = bad
    env = _env()
    _settle(env, 3000)
    inp = TickInputs(1.0, None, (vals[2], vals[3], vals[4]), vals[0], vals[1], True, 0, 0)
    trip = env.check(inp, 0.0)
    assert trip is not None and "non-finite" in trip.reason
    assert env.command(Command(3000, 10.0), 1.01) == 0


def test_participant_ceiling_binds_controller_commands_but_not_open_loop_holds():
    env = SafetyEnvelope(SafetyLimits(q_max=16000, rate_limit_ticks_per_s=1e9),
                         HandLimits(0, 19000))
    env.set_participant(10000, ForceMap())
    ceiling = env.ceiling
    assert ceiling is not None and ceiling < 15000
    env.command(Command(0.0), 0.0)  # a run's first command starts from open
    assert env.command(Command(15000, 30.0), 0.5) == int(ceiling)
    assert env.command(Command(15000, None, True), 1.0) == 15000
    assert env.command(Command(18000, None, True), 2.0) == 16000  # protocol q_max still binds
