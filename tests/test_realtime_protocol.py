"""A protocol's ``realtime:`` section: validated by the schema, built into RealtimeSettings, and
overridden by ``--rt`` on the command line."""

# not timing: parses the realtime: section; no thread runs
from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.control.realtime import RealtimeSettings
from orchestrator.protocol import ProtocolError, parse_text, validate_text
from orchestrator.run.realtime_request import RealtimeRequest, settings_from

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
    asked = RealtimeRequest(rt=85, lock_memory=True)
    assert settings_from(asked, p) == RealtimeSettings(85, True, (1,))
    assert settings_from(RealtimeRequest(), p).priority == 70
    assert settings_from(RealtimeRequest(), p, use_protocol=False) == RealtimeSettings()


@pytest.mark.parametrize("prio", ["0", "99", "120", "-5", "high"])
def test_rt_outside_1_to_98_is_refused_by_the_command_line(prio, tmp_path, capsys):
    from orchestrator.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["dry-run", str(ROOT / "protocols/step.yaml"), f"--rt={prio}",
              "--sessions", str(tmp_path / "s")])
    assert stop.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "argument --rt" in last and "1-98" in last and "rtprio" not in last
    assert not (tmp_path / "s").exists()


def test_a_priority_outside_the_range_is_no_permission_problem():
    from orchestrator.control import realtime as rt

    (refused,) = rt.refusals(RealtimeSettings(priority=120))
    assert "outside" in refused.text and "1-98" in refused.text
    assert refused.grant is None and "CAP_SYS_NICE" not in refused.text


def test_a_cpu_that_does_not_exist_is_named_with_the_cpus_there_are(tmp_path, capsys):
    from orchestrator.cli import main
    from orchestrator.control import realtime as rt

    missing = max(rt.present_cpus()) + 5
    proto = tmp_path / "cpu.yaml"
    proto.write_text(BASE + f"realtime: {{cpu: [{missing}]}}\n")
    code = main(["dry-run", str(proto), "--realtime", "--sessions", str(tmp_path / "s")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert f"cpu {missing} does not exist" in err
    assert ", ".join(map(str, rt.present_cpus())) in err
    assert "setcap" not in err and "limits.d" not in err
    assert not (tmp_path / "s").exists()
