"""The example plug-in package (examples/force_matching) installed into the environment makes
its phase kind and controller type usable from YAML and from every command, and the core
names neither: validate, schema, diagram, dry-run, a SIGKILL then resume, analyze, plugins."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import sigkill_once_written
from tests.plugin_dists import EXAMPLE, ROOT, ensure_example_installed, handshake

PROTOCOL = EXAMPLE / "force_matching.yaml"


@pytest.fixture(scope="module", autouse=True)
def installed() -> None:
    ensure_example_installed()


def test_plugins_lists_the_example_kind_and_controller_with_their_package() -> None:
    proc = handshake(["plugins", "--json"])
    assert proc.returncode == 0, proc.stderr
    entries = {e["name"]: e for e in json.loads(proc.stdout)}
    fm, lf = entries["force_matching"], entries["lead_then_follow"]
    assert (fm["what"], fm["package"], fm["version"]) == ("phase kind",
                                                          "handshake-force-matching", "0.1.0")
    assert (lf["what"], lf["package"]) == ("controller type", "handshake-force-matching")
    assert entries["user_study"]["package"] == "handshake-orchestrator"
    table = handshake(["plugins"])
    assert "force_matching" in table.stdout and "handshake-force-matching" in table.stdout


def test_validate_schema_and_diagram_know_the_plug_in() -> None:
    proc = handshake(["validate", str(PROTOCOL)])
    assert proc.returncode == 0 and "force_matching" in proc.stdout, proc.stderr
    schema = json.loads(handshake(["schema"]).stdout)
    assert "force_matching" in schema["$defs"]["phase"]["properties"]["kind"]["enum"]
    assert "targets_n" in schema["$defs"]["force_matching"]["properties"]
    assert "t_switch_s" in schema["$defs"]["controller_lead_then_follow"]["properties"]
    diagram = handshake(["diagram", str(PROTOCOL)])
    assert diagram.returncode == 0 and "force_matching" in diagram.stdout


def test_the_plug_in_schema_reports_a_bad_value_at_file_line_col(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(PROTOCOL.read_text().replace("t_switch_s: 1.0", "t_switch_s: -1")
                   .replace("tolerance_n: 1.5", "tolerance_n: 1.5\n    extra_key: 3"))
    proc = handshake(["validate", str(bad)])
    assert proc.returncode == 2
    assert f"{bad}:9:" in proc.stderr and "t_switch_s is -1" in proc.stderr
    assert "unknown key 'extra_key'" in proc.stderr


def test_a_dry_run_of_the_example_writes_targets_errors_and_the_lead_then_follow_trials(
    tmp_path: Path,
) -> None:
    proc = handshake(["dry-run", str(PROTOCOL), "--participant", "F01", "--sessions",
                      str(tmp_path), "--quiet"])
    assert proc.returncode == 0, proc.stderr
    session = Path(proc.stdout.strip().splitlines()[-1])
    header = (session / "02-force_matching.csv").read_text().splitlines()[0].split(",")
    assert header[:5] == ["FSR1", "FSR2", "FSR3", "q_output", "q_ref"]
    assert header[-5:] == ["target_n", "error_n", "matched", "t_board_s", "t_sample_s"]
    assert sorted(p.name for p in session.glob("0[4-7]-user_study-*.csv"))
    trials = json.loads((session / "manifest.json").read_text())["schedule"]["trials"]
    assert [t["controller"] for t in trials if t["kind"] == "user_study"].count("LF") == 2
    # analyze reports the plug-in's own section
    out = tmp_path / "analysis"
    proc = handshake(["analyze", str(session), "--out", str(out), "--json", "--no-figures"])
    assert proc.returncode == 0, proc.stderr
    sections = json.loads(proc.stdout)["sections"]
    assert sections[0]["title"] == "Grip-force matching"
    rows = json.loads((out / "tables" / "tables.json").read_text())["force_matching_by_target"]
    assert [r["target_n"] for r in rows] == [5.0, 10.0, 15.0, 20.0]
    assert all(r["n"] == 2 for r in rows)
    assert "## Grip-force matching" in (out / "report.md").read_text()


def test_a_sigkilled_example_run_resumes_to_completion(tmp_path: Path) -> None:
    fast = tmp_path / "force_matching.yaml"
    fast.write_text(PROTOCOL.read_text().replace(
        "    mode: auto\n", "    mode: auto\n    auto_speed_ticks_per_s: 6000\n"))
    sessions = tmp_path / "sessions"
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "dry-run", str(fast), "--realtime",
         "--participant", "F02", "--sessions", str(sessions), "--quiet"],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    target, _ = sigkill_once_written(proc, sessions, "F02/*/02-force_matching.csv",
                                  "the force-matching trial")
    session = target.parent
    resumed = handshake(["resume", str(session), "--dry-run", "--quiet"])
    assert resumed.returncode == 0, resumed.stderr
    manifest = json.loads((session / "manifest.json").read_text())
    assert manifest["status"] == "completed" and manifest["resumes"][0]["at_trial"] == 2
    assert (session / "02-force_matching-interrupted-1.csv").is_file()
    assert (session / "07-user_study-" f"{manifest['schedule']['trials'][6]['controller']}.csv"
            ).is_file()


def test_the_core_never_names_the_example() -> None:
    for folder in ("orchestrator", "hardware"):
        for path in (ROOT / folder).rglob("*.py"):
            text = path.read_text(encoding="utf-8")
            assert "force_matching" not in text and "lead_then_follow" not in text, path


def test_lead_then_follow_ramps_w_from_lead_to_follow_over_t_switch() -> None:
    from orchestrator.control.controllers import ControllerInputs, controller_from_spec
    from orchestrator.protocol.registry import build_registry

    ensure_example_installed()
    types = build_registry().controllers
    lf = controller_from_spec("LF", {"type": "lead_then_follow", "F_int": 17.4,
                                     "t_switch_s": 1.0}, types)
    inp = ControllerInputs(F_h_delayed=5.0, contact=True)
    forces = []
    for t in (0.0, 0.25, 0.5, 1.0, 3.0):
        inp.t_contact_s = t
        forces.append(lf.step(inp))
    # w = t / t_switch: F_r = w * F_h + (1 - w) * F_int, from F_int (lead) to F_h (follow)
    assert forces == pytest.approx([17.4, 14.3, 11.2, 5.0, 5.0])
