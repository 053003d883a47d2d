"""A protocol's ``realtime:`` section: validated by the schema, built into RealtimeSettings, and
overridden by ``--rt`` on the command line."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from orchestrator.control.realtime import RealtimeSettings
from orchestrator.protocol import ProtocolError, parse_text, validate_text
from orchestrator.realtime import settings_from

ROOT = Path(__file__).resolve().parents[1]
BASE = (ROOT / "protocols/step.yaml").read_text()


def test_realtime_section_is_built():
    p = parse_text(BASE + "realtime: {priority: 70, lock_memory: true, cpu: [1]}\n")
    assert p.realtime == RealtimeSettings(70, True, (1,))
    assert parse_text(BASE + "realtime: {cpu: 0}\n").realtime.cpu == (0,)
    assert parse_text(BASE).realtime == RealtimeSettings()
    assert not parse_text(BASE).realtime.wanted


@pytest.mark.parametrize("section, word", [
    ("{priority: 0}", "priority"), ("{priority: 99}", "priority"),
    ("{lock_memory: 1}", "lock_memory"), ("{cpu: -1}", "cpu"), ("{nice: 5}", "nice"),
])
def test_bad_realtime_settings_are_refused_with_a_line(section, word):
    problems = validate_text(BASE + f"realtime: {section}\n", "p.yaml")
    assert problems, section
    assert any(word in p.message and p.line > 1 for p in problems), problems
    with pytest.raises(ProtocolError):
        parse_text(BASE + f"realtime: {section}\n")


def test_command_line_overrides_the_protocol():
    p = parse_text(BASE + "realtime: {priority: 70, cpu: [1]}\n")
    args = argparse.Namespace(rt=85, lock_memory=True)
    assert settings_from(args, p) == RealtimeSettings(85, True, (1,))
    assert settings_from(argparse.Namespace(rt=None, lock_memory=False), p).priority == 70
    assert settings_from(argparse.Namespace(rt=None, lock_memory=False), p,
                         use_protocol=False) == RealtimeSettings()
