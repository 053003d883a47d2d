"""The shipped protocols and the population are package data read with importlib.resources,
taken from the checkout's own protocols/ folder (one source of truth), so a wheel finds them
wherever it runs. Any command takes a shipped protocol by name; `handshake protocols` lists
them and copies one for editing. (.ci/run installs the wheel into a fresh venv outside the
checkout and dry-runs a shipped protocol by name there.)"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from orchestrator import shipped
from orchestrator.cli import main
from orchestrator.simulation import population_file
from tests.plugin_dists import ROOT, handshake

PROTOCOLS = ROOT / "protocols"


def test_the_package_data_is_the_checkouts_protocols_folder_so_the_two_cannot_drift() -> None:
    assert Path(str(shipped.folder())).resolve() == PROTOCOLS.resolve()
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]["orchestrator.shipped"]
    packed = {p.relative_to(PROTOCOLS) for g in globs
              for p in PROTOCOLS.glob(g.removeprefix("protocols/"))}
    shipped_files = {p.relative_to(PROTOCOLS) for p in PROTOCOLS.rglob("*.yaml")
                     if "local" not in p.relative_to(PROTOCOLS).parts}
    assert packed == shipped_files  # every protocol and the population, no lab drafts
    assert population_file.DEFAULT_PATH.resolve() == (
        PROTOCOLS / "simulation" / "population.yaml").resolve()


def test_handshake_protocols_lists_every_shipped_protocol(capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    assert main(["protocols", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == sorted(p.stem for p in PROTOCOLS.glob("*.yaml"))
    assert all(r["description"] for r in rows)


def test_copy_writes_an_editable_copy_and_never_overwrites_one_unasked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dest = tmp_path / "protocols" / "local"
    assert main(["protocols", "copy", "user_study", f"{dest}/"]) == 0
    copy = dest / "user_study.yaml"
    said = capsys.readouterr()
    assert said.out.strip() == str(copy)
    assert "its name: is still 'user_study'" in said.err  # the copy's sessions would look shipped
    assert copy.read_bytes() == (PROTOCOLS / "user_study.yaml").read_bytes()
    assert main(["protocols", "copy", "user_study", f"{dest}/"]) == 2
    assert "already exists; allowed: another name, or --force" in capsys.readouterr().err
    assert main(["protocols", "copy", "user_stduy", str(tmp_path / "x.yaml")]) == 2
    assert "no shipped protocol 'user_stduy'; allowed: calibrate_q0," in capsys.readouterr().err


def test_a_shipped_protocol_runs_by_name_from_another_folder(tmp_path: Path) -> None:
    proc = handshake(["dry-run", "step", "--participant", "W01", "--sessions",
                      str(tmp_path / "s"), "--quiet"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    session = Path(proc.stdout.strip().splitlines()[-1])
    manifest = json.loads((session / "manifest.json").read_text())
    assert Path(manifest["protocol_file"]).resolve() == (PROTOCOLS / "step.yaml").resolve()
    assert (session / "protocol.yaml").read_bytes() == (PROTOCOLS / "step.yaml").read_bytes()


def test_a_name_that_is_neither_a_file_nor_a_shipped_protocol_says_both(tmp_path: Path) -> None:
    proc = handshake(["validate", "nosuch"], cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == (
        "nosuch:1:1: cannot read the file (No such file or directory); allowed: a readable "
        "YAML file, or a shipped protocol's name (`handshake protocols` lists them)")


def test_a_file_in_the_current_folder_wins_over_a_shipped_name(tmp_path: Path) -> None:
    (tmp_path / "step").write_text("name: mine\nphases:\n  - {kind: step, repeats: 1}\n")
    proc = handshake(["validate", "step"], cwd=tmp_path)
    assert proc.returncode == 0 and "ok: mine" in proc.stdout, proc.stdout + proc.stderr
