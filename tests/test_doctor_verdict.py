"""``handshake doctor`` says "ready for a session" only when it checked both ports: without
them it says what was not checked and how to check it."""

from __future__ import annotations

import json

from orchestrator.cli import main
from orchestrator.commands.doctor import verdict


def test_without_ports_the_doctor_never_says_ready_for_a_session(capsys) -> None:
    code = main(["doctor", "--probe-seconds", "0.05"])
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert "ready for a session" not in last
    if code == 0:  # a busy machine may fail the timer check; then the line says fix the ✗
        assert "the hand and sensors ports were not checked" in last
        assert "--hand PORT --sensors PORT" in last


def test_the_json_names_the_ports_not_checked(capsys) -> None:
    main(["doctor", "--json", "--probe-seconds", "0.05", "--hand", "qbsim://rig"])
    assert json.loads(capsys.readouterr().out)["ports_unchecked"] == ["sensors"]
    main(["doctor", "--json", "--probe-seconds", "0.05", "--hand", "qbsim://rig",
          "--sensors", "fsrsim://rig"])
    assert json.loads(capsys.readouterr().out)["ports_unchecked"] == []


def test_the_verdict_words() -> None:
    assert verdict([], []) == "ready for a session"
    assert verdict(["x"], ["hand"]) == "fix the ✗ lines before a session"
    one = verdict([], ["sensors"])
    assert "the sensors port was not checked" in one and "--sensors PORT" in one
    assert "ready for a session" not in one
