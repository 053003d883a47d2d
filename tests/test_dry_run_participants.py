"""Dry runs without --participant are new simulated people: sim01, then sim02, ..."""

from __future__ import annotations

from pathlib import Path

from orchestrator.cli import main as handshake

STEP = Path(__file__).resolve().parent.parent / "protocols" / "step.yaml"


def test_each_dry_run_without_a_participant_gets_the_next_free_simulated_id(
    tmp_path: Path, capsys
) -> None:
    paths = []
    for _ in range(2):
        assert handshake(["dry-run", str(STEP), "--sessions", str(tmp_path), "--quiet"]) == 0
        paths.append(Path(capsys.readouterr().out.strip().splitlines()[-1]))
    assert [p.parent.name for p in paths] == ["sim01", "sim02"]
