"""Every safety limit has a hard bound, refused with file:line:col, the range and why; the
current trip is also bounded by the hand's own current limit, read at connect."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.cli import main as handshake
from orchestrator.control.clock import VirtualClock
from orchestrator.protocol import validate_text
from orchestrator.run.launch import LaunchError, execute, prepare_new
from orchestrator.simulation.rig import build_sim_rig

UNSAFE = """\
name: unsafe
safety:
  f_h_trip_n: 800
  current_trip_ma: 5000
  sensor_watchdog_s: 30
  rate_limit_ticks_per_s: 1000000
phases:
  - kind: step
"""


def test_each_limit_above_its_hard_bound_is_refused_with_the_range_and_why() -> None:
    problems = [str(p) for p in validate_text(UNSAFE, "unsafe.yaml")]
    assert len(problems) == 4
    assert problems[0] == ("unsafe.yaml:3:15: safety.f_h_trip_n is 800, out of range; allowed: "
                           "more than 0, at most 140 (the ISO/TS 15066 quasi-static force limit "
                           "for the hand and fingers)")
    assert problems[1].startswith("unsafe.yaml:4:20: safety.current_trip_ma is 5000") and (
        "at most 750" in problems[1])
    assert problems[2].startswith("unsafe.yaml:5:22: safety.sensor_watchdog_s is 30") and (
        "at most 1 (" in problems[2])
    assert "unsafe.yaml:6:27: safety.rate_limit_ticks_per_s is 1000000" in problems[3]


def test_a_force_ceiling_at_or_above_the_trip_is_refused() -> None:
    text = "name: x\nsafety:\n  f_max_n: 90\n  f_h_trip_n: 80\nphases:\n  - kind: step\n"
    (problem,) = validate_text(text, "x.yaml")
    assert str(problem).startswith("x.yaml:3:12: safety.f_max_n 90 N is not below "
                                   "safety.f_h_trip_n 80 N")


def _one_step_session(tmp_path: Path, participant: str) -> tuple:
    """A prepared one-trial step session on a simulated rig, and its SoftHand emulator."""
    from hardware.urls.protocol_qbsim import emulator_for

    protocol = tmp_path / "p.yaml"
    protocol.write_text("name: p\nphases:\n  - kind: step\n    repeats: 1\n")
    clock = VirtualClock()
    prepared = prepare_new(protocol, participant, tmp_path / "s", clock, mode="dry-run")
    rig = build_sim_rig(prepared, clock)
    return prepared, clock, rig, emulator_for(rig.hand.port)


def test_a_current_trip_above_the_hands_own_limit_stops_before_activation(
    tmp_path: Path,
) -> None:
    prepared, clock, rig, emu = _one_step_session(tmp_path, "B01")
    emu.current_limit_ma = 700  # a hand configured below the protocol's 740 mA trip
    with pytest.raises(LaunchError, match=r"current_trip_ma 740 mA is above the hand's own "
                                          r"current limit of 700 mA") as err:
        execute(prepared, clock=clock, hand=rig.hand, board=rig.board,
                sessions_root=tmp_path / "s")
    assert err.value.exit_code == 2
    assert emu.active is False
    assert not list((tmp_path / "s").glob("B01/*"))  # refused before a trial: no folder kept


def test_a_run_that_cannot_be_set_up_once_the_hand_is_on_opens_it_and_says_why(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    import json

    import orchestrator.run.launch as launch

    prepared, clock, rig, emu = _one_step_session(tmp_path, "B02")
    seen: list[bool] = []

    def setup_fails(**_kw: object) -> None:  # e.g. a plug-in's controller failing to build
        seen.append(bool(emu.onoff))
        raise RuntimeError("the controller's calibration file vanished")

    monkeypatch.setattr(launch, "Orchestrator", setup_fails)
    with pytest.raises(LaunchError, match=r"run aborted before its first trial \(the hand was "
                                          r"opened\): RuntimeError: the controller's") as err:
        execute(prepared, clock=clock, hand=rig.hand, board=rig.board,
                sessions_root=tmp_path / "s")
    assert err.value.exit_code == 1
    assert seen == [True]  # the hand was on when the set-up failed
    assert emu.refs == [0, 0] and not emu.onoff  # opened, then switched off
    manifest = json.loads((prepared.session.path / "manifest.json").read_text())
    assert manifest["status"] == "aborted" and manifest["hand_opened"] is True
    assert "calibration file vanished" in manifest["reason"]


def test_validate_exits_2_on_an_unsafe_protocol(tmp_path: Path, capsys) -> None:
    path = tmp_path / "unsafe.yaml"
    path.write_text(UNSAFE)
    assert handshake(["validate", str(path)]) == 2
    assert "at most 140" in capsys.readouterr().err


def test_a_watchdog_shorter_than_two_sensor_frames_is_refused_where_it_is_set() -> None:
    text = ("name: wd\nhardware:\n  sensors: {rate_hz: 20}\nsafety:\n  sensor_watchdog_s: 0.01\n"
            "phases:\n  - kind: step\n")
    (problem,) = validate_text(text, "wd.yaml")
    assert str(problem).startswith("wd.yaml:5:22: safety.sensor_watchdog_s 0.01 s is shorter "
                                   "than two sensor frames at hardware.sensors.rate_hz 20")
    assert "allowed: at least 0.11 s" in str(problem)
    # the default watchdog (0.25 s) against a slow board: reported at the rate instead
    (problem,) = validate_text("name: wd\nhardware:\n  sensors: {rate_hz: 5}\nphases:\n"
                               "  - kind: step\n", "wd.yaml")
    assert str(problem).startswith("wd.yaml:3:22: safety.sensor_watchdog_s 0.25 s")
    assert not validate_text(text.replace("0.01", "0.11"), "wd.yaml")
