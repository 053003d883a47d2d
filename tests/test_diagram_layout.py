"""The dot diagram is fit to look at: a phase's trials stack in one column (a 15-trial study
is not thousands of points wide) and no state is drawn as if a run were in it."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from orchestrator.protocol import load_protocol
from orchestrator.protocol.schedule import build_schedule
from orchestrator.run.machine import diagram

ROOT = Path(__file__).resolve().parent.parent


def _dot(name: str) -> str:
    protocol = load_protocol(ROOT / "protocols" / f"{name}.yaml")
    return diagram(build_schedule(protocol, "P01").trials, protocol.kind_of, protocol.name,
                   "dot")


def test_no_state_is_coloured_active_and_the_layout_runs_top_to_bottom() -> None:
    source = _dot("user_study")
    assert "rankdir=TB" in source
    assert "darksalmon" not in source and "color=red" not in source
    setup = next(line for line in source.splitlines() if line.strip().startswith("setup ["))
    assert "fillcolor=white" in setup
    # every trial's sub-states are drawn (tNN-ready ... tNN-suspended), 16 trials here
    assert len(re.findall(r'"user_study\.t\d\d-questions"', source)) >= 15


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz's dot is not installed")
def test_the_rendered_user_study_is_narrow() -> None:
    svg = subprocess.run(["dot", "-Tsvg"], input=_dot("user_study"), capture_output=True,
                         text=True, check=True).stdout
    width = float(re.search(r'<svg width="(\d+)pt"', svg).group(1))
    assert width < 1200, f"{width} pt wide"
