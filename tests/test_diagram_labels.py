"""The rendered dot diagram has no label drawn over another: the emergency edges of every
phase used to put their "emergency" labels in one pile at the emergency node."""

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
TEXT = re.compile(r'<text text-anchor="(\w+)" x="([-\d.]+)" y="([-\d.]+)"[^>]*>([^<]*)</text>')
CHAR_PT, LINE_PT = 7.0, 14.0  # Times at 14 pt, as Graphviz draws the labels


def _dot(name: str) -> str:
    protocol = load_protocol(ROOT / "protocols" / f"{name}.yaml")
    return diagram(build_schedule(protocol, "P01").trials, protocol.kind_of, protocol.name,
                   "dot")


def _boxes(svg: str) -> list[tuple[str, float, float, float, float]]:
    """(text, left, top, right, bottom) of every text Graphviz drew."""
    out = []
    for anchor, x, y, text in TEXT.findall(svg):
        w = CHAR_PT * len(text)
        left = float(x) - {"middle": w / 2, "start": 0.0}.get(anchor, w)
        out.append((text, left, float(y) - 11.0, left + w, float(y) - 11.0 + LINE_PT))
    return out


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz's dot is not installed")
@pytest.mark.parametrize("name", ["full_study", "step", "user_study"])
def test_no_label_is_drawn_over_another(name: str) -> None:
    svg = subprocess.run(["dot", "-Tsvg"], input=_dot(name), capture_output=True, text=True,
                         check=True).stdout
    boxes = _boxes(svg)
    over = [(a[0], b[0]) for i, a in enumerate(boxes) for b in boxes[i + 1:]
            if a[1] < b[3] and b[1] < a[3] and a[2] < b[4] and b[2] < a[4]]
    assert over == []


def test_the_emergency_edges_are_dashed_and_the_node_says_so_once() -> None:
    source = _dot("full_study")
    into = [ln for ln in source.splitlines() if "-> emergency [" in ln]
    assert len(into) >= 6  # setup, every phase, and emergency itself
    assert all("style=dashed" in ln and "label=" not in ln for ln in into)
    assert source.count("from every state") == 1
