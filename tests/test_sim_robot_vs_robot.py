"""Robot vs robot (5.10-5.12) analytically and simulated with the 120 ms delay, and its CLI."""

from __future__ import annotations

import json

import pytest
from hypothesis import given
from hypothesis import strategies as st

from orchestrator.cli import main
from orchestrator.control.controllers import PRESETS, Controller
from orchestrator.simulation.robot_vs_robot import HandResponse, equilibrium, simulate

A10 = Controller("A", 0.5, 10.0)
B100 = Controller("B", 0.5, 100.0)
IDEAL = HandResponse(time_constant_s=1e-4, max_rate_n_per_s=1e9)


def test_thesis_example_equilibrium_is_40_and_70():
    assert equilibrium(A10, B100) == pytest.approx((40.0, 70.0))


@given(st.floats(0, 200), st.floats(0, 200))
def test_half_weights_give_two_thirds_one_third_and_a_third_of_the_gap(fa_int, fb_int):
    fa, fb = equilibrium(Controller("A", 0.5, fa_int), Controller("B", 0.5, fb_int))
    assert fa == pytest.approx(2 / 3 * fa_int + 1 / 3 * fb_int, abs=1e-9)  # (5.10)
    assert fb == pytest.approx(2 / 3 * fb_int + 1 / 3 * fa_int, abs=1e-9)  # (5.11)
    assert abs(fa - fb) == pytest.approx(abs(fa_int - fb_int) / 3, abs=1e-9)  # (5.12)


@given(st.floats(0, 0.99), st.floats(0, 1), st.floats(0, 100), st.floats(0, 100))
def test_general_equilibrium_is_a_fixed_point_of_both_laws(wa, wb, fia, fib):
    a, b = Controller("A", wa, fia), Controller("B", wb, fib)
    fa, fb = equilibrium(a, b)
    assert a.target(fb) == pytest.approx(fa, abs=1e-7)
    assert b.target(fa) == pytest.approx(fb, abs=1e-7)


def test_c1_vs_c1_stays_at_zero_and_c2_vs_c2_both_squeeze_17_4_within_a_handshake():
    r = simulate(PRESETS["C1"], PRESETS["C1"], delay_s=0.12, seconds=1.0)
    assert r.converged and max(r.force_a + r.force_b) == 0.0
    r = simulate(PRESETS["C2"], PRESETS["C2"], delay_s=0.12, seconds=1.0)
    assert r.converged and r.final_a == pytest.approx(17.4) and r.final_b == pytest.approx(17.4)


def test_10_and_100_newton_settle_at_40_and_70():
    # With the delay alone (an ideal hand) the pair settles inside the 1.0 s handshake ...
    ideal = simulate(A10, B100, delay_s=0.12, seconds=1.0, response=IDEAL)
    assert ideal.converged and ideal.settle_s < 1.0
    # ... the default hand's lag adds ~0.2 s: 1.5 s are enough, at 1.0 s it is within 1.5 %.
    real = simulate(A10, B100, delay_s=0.12, seconds=1.5)
    assert real.converged
    assert (real.final_a, real.final_b) == pytest.approx((40.0, 70.0), abs=0.4)
    short = simulate(A10, B100, delay_s=0.12, seconds=1.0)
    assert (short.final_a, short.final_b) == pytest.approx((40.0, 70.0), rel=0.015)


def test_c4_vs_c5_converges_within_a_handshake():
    r = simulate(PRESETS["C4"], PRESETS["C5"])
    assert r.converged and r.settle_s <= 1.0
    assert (r.equilibrium_a, r.equilibrium_b) == pytest.approx((23.0, 28.6))


def test_hand_force_rises_no_faster_than_its_top_rate():
    r = simulate(Controller("A", 0.0, 50.0), Controller("B", 0.0, 50.0), seconds=0.3)
    steps = [b - a for a, b in zip(r.force_a, r.force_a[1:], strict=False)]
    assert max(steps) <= HandResponse().max_rate_n_per_s * 0.001 + 1e-12


def test_cli_json_has_the_agreed_keys(capsys):
    assert main(["sim", "robot-vs-robot", "--intrinsic-a", "10", "--intrinsic-b", "100",
                 "--weight-a", "0.5", "--weight-b", "0.5", "--seconds", "1.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"force_a", "force_b", "equilibrium_a", "equilibrium_b", "converged"} <= set(out)
    assert out["converged"] is True and out["equilibrium_b"] == pytest.approx(70.0)


def test_cli_presets_text_and_plot(tmp_path, capsys):
    png = tmp_path / "rvr.png"
    assert main(["sim", "robot-vs-robot", "--a", "C2", "--b", "C2", "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "17.400 N" in text and "converged" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["sim", "robot-vs-robot", "--weight-a", "2"]) == 2
