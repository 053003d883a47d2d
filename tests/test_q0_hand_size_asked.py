"""calibrate_q0 with ``mode: hand_size`` and no ``hand_size:`` asks for the code: at the
terminal in ``run``, through ``--info hand_size=N``, and in a dry run the simulated participant
gives their own hand size — never a ``KeyError: None`` mid-run."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from orchestrator.control.clock import MonotonicClock
from orchestrator.operator.info_prompt import ask_missing
from orchestrator.protocol import load_protocol
from orchestrator.run.launch import LaunchError, prepare_new
from orchestrator.simulation import population
from tests.plugin_dists import handshake

TEXT = ("name: by_hand\nphases:\n  - {kind: calibrate_q0, mode: hand_size}\n"
        "  - {kind: step, repeats: 1, levels: [8000], hold_s: 1}\n")
TABLE = {1: 8500, 2: 9000, 3: 10000, 4: 11000, 5: 12000}


@pytest.fixture
def protocol(tmp_path: Path) -> Path:
    path = tmp_path / "by_hand.yaml"
    path.write_text(TEXT)
    return path


def _manifest(stdout: str) -> dict:
    session = Path(stdout.strip().splitlines()[-1])
    return json.loads((session / "manifest.json").read_text())


def test_a_dry_run_takes_the_simulated_participants_own_hand_size(protocol: Path,
                                                                   tmp_path: Path) -> None:
    proc = handshake(["dry-run", str(protocol), "--participant", "sim07", "--sessions",
                      str(tmp_path / "s"), "--quiet"])
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    manifest = _manifest(proc.stdout)
    own = population.draw("sim07", 0).hand_size
    assert manifest["status"] == "completed"
    assert manifest["participant_info"]["hand_size"] == own and manifest["q0"] == TABLE[own]


def test_info_gives_the_hand_size(protocol: Path, tmp_path: Path) -> None:
    proc = handshake(["dry-run", str(protocol), "--participant", "sim07", "--sessions",
                      str(tmp_path / "s"), "--quiet", "--info", "hand_size=4"])
    assert proc.returncode == 0, proc.stderr
    assert _manifest(proc.stdout)["q0"] == TABLE[4]


def test_run_asks_for_it_at_the_terminal_and_refuses_to_start_without_it(
        protocol: Path, tmp_path: Path) -> None:
    fields = load_protocol(protocol).participant_info
    asked: list[str] = []
    answers = ask_missing(fields, {}, ask=lambda prompt: asked.append(prompt) or "3",
                          out=io.StringIO())
    assert answers == {"hand_size": "3"} and "hand-size code" in asked[0]
    with pytest.raises(LaunchError, match="--info hand_size=VALUE"):
        prepare_new(protocol, "P01", tmp_path / "s", MonotonicClock(), mode="run", info={})
    assert not (tmp_path / "s").exists()  # refused before any session folder
