"""The motor's closed form is the ODE it documents: a fine Euler integration agrees with it."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.sim.motor import MotorPlant


def euler(refs: list[tuple[float, float]], until: float, speed: float, kp: float,
          dt: float = 1e-5) -> np.ndarray:
    """q on a 1 ms grid for dq/dt = clip(kp (ref - q), +-speed), integrated in tiny steps."""
    times = np.arange(0.0, until, dt)
    ref = np.zeros_like(times)
    for t, r in refs:
        ref[times >= t] = r
    q, out = 0.0, []
    every = round(1e-3 / dt)
    for i, r in enumerate(ref.tolist()):
        if i % every == 0:
            out.append(q)
        q += min(speed, max(-speed, kp * (float(r) - q))) * dt
    return np.array(out)


@settings(max_examples=8, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 0.4), st.integers(0, 19000)), min_size=1, max_size=3),
       st.sampled_from([(20000.0, 40.0), (5000.0, 80.0)]))
def test_closed_form_follows_the_ode_within_a_tick(steps, gains) -> None:
    speed, kp = gains
    refs = sorted((round(t, 3), float(r)) for t, r in steps)
    m = MotorPlant(speed_ticks_per_s=speed, kp=kp)
    got, pending = [], list(refs)
    for k in range(600):  # 0.6 s on a 1 ms grid
        t = k * 1e-3
        while pending and pending[0][0] <= t + 1e-12:
            m.set_reference(pending.pop(0)[1], t)
        got.append(m.position(t))
    want = euler(refs, 0.6, speed, kp)
    assert np.max(np.abs(np.array(got) - want)) < 1.0  # ticks; the device reports whole ticks


def test_asking_often_or_rarely_gives_the_same_positions() -> None:
    a, b = MotorPlant(), MotorPlant()
    for m in (a, b):
        m.set_reference(15000, 0.0)
    for t in np.arange(0.0, 0.4, 0.0001):
        b.position(float(t))  # b is asked 4000 times, a never
    a.set_reference(3000, 0.4)
    b.set_reference(3000, 0.4)
    assert [a.position(t) for t in (0.45, 0.6, 1.0)] == [b.position(t) for t in (0.45, 0.6, 1.0)]
