"""An installed wheel has no rigs/ or protocols/ folder: the shipped rig profiles are given by
name (`--rig sim`, `handshake validate sim`), messages name them as "the shipped rig 'sim'",
and a path to a shipped file that is not there says which name to give instead."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.cli import main


@pytest.fixture
def elsewhere(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A folder outside the checkout, no rig profile found by default."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("HANDSHAKE_RIG", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    return tmp_path


def test_validate_names_the_shipped_rig_not_a_file_the_user_does_not_have(
        elsewhere: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", "step", "sim", "sim-softhand2"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].endswith("on the shipped rig 'sim'"), out[0]
    assert out[1].startswith("sim: ok: the shipped rig 'sim', hand softhand")
    assert out[2].startswith("sim-softhand2: ok: the shipped rig 'sim-softhand2'")
    assert not any("rigs/" in line for line in out)


def test_rig_accepts_a_shipped_rigs_name(elsewhere: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", "step", "--rig", "sim-softhand2"]) == 0
    assert capsys.readouterr().out.strip().endswith("on the shipped rig 'sim-softhand2'")
    assert main(["rig", "show", "--rig", "sim"]) == 0
    out = capsys.readouterr().out
    assert "the shipped rig 'sim'" in out
    assert out.strip().splitlines()[-1] == "shipped rigs (--rig NAME): sim, sim-softhand2"


@pytest.mark.parametrize(("argv", "hint"), [
    (["validate", "rigs/sim.yaml"], "for the shipped rig 'sim', give its name alone: sim"),
    (["validate", "step", "--rig", "rigs/sim.yaml"],
     "for the shipped rig 'sim', give its name alone: sim"),
    (["validate", "protocols/step.yaml"],
     "for the shipped protocol 'step', give its name alone: step"),
], ids=["validate-rig-path", "rig-option-path", "protocol-path"])
def test_a_missing_path_to_a_shipped_file_says_to_give_its_name(
        argv: list[str], hint: str, elsewhere: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot read the file" in err[0] and err[0].endswith(hint), err
