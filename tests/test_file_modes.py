"""Every file a session or a study writes has one mode, what the umask gives a new file: a
lab-mate who may read the trial CSVs may read the manifest, the stored q0 and study.yaml
too (the atomic writes used to keep tempfile's 0600)."""

from __future__ import annotations

import os
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from orchestrator.cli import main
from tests.study_helpers import make_study


@contextmanager
def umask(mask: int) -> Iterator[None]:
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def modes(root: Path) -> dict[str, int]:
    return {str(p.relative_to(root)): stat.S_IMODE(p.stat().st_mode)
            for p in root.rglob("*") if p.is_file()}


@pytest.mark.parametrize("mask", [0o002, 0o022, 0o077])
def test_every_session_file_and_the_stored_q0_follow_the_umask(tmp_path: Path,
                                                               mask: int) -> None:
    protocol = tmp_path / "q0.yaml"
    protocol.write_text(
        "name: q0_then_step\nhardware:\n  hand: {url: 'qbsim://rig'}\n"
        "  sensors: {url: 'fsrsim://rig'}\nphases:\n"
        "  - {kind: calibrate_q0, mode: auto, auto_speed_ticks_per_s: 6000}\n"
        "  - {kind: step, levels: [8000], hold_s: 0.5, repeats: 1}\n")
    with umask(mask):
        assert main(["dry-run", str(protocol), "--sessions", str(tmp_path / "s"),
                     "--participant", "P01", "--quiet"]) == 0
    found = modes(tmp_path / "s")
    assert "P01/q0.json" in found
    assert any(name.endswith("manifest.json") for name in found)
    assert any(name.endswith(".csv") for name in found)
    assert set(found.values()) == {0o666 & ~mask}, found


@pytest.mark.parametrize("mask", [0o002, 0o027])
def test_study_yaml_and_the_study_folder_follow_the_umask(tmp_path: Path, mask: int) -> None:
    with umask(mask):
        folder, _protocol = make_study(tmp_path, 2)
    found = modes(folder)
    assert "study.yaml" in found
    assert set(found.values()) == {0o666 & ~mask}, found


@pytest.mark.parametrize("mask", [0o002, 0o077])
def test_the_session_lsl_log_follows_the_umask(tmp_path: Path, mask: int) -> None:
    from orchestrator.lab.lsl_log import liblsl_stderr_to

    with umask(mask), liblsl_stderr_to(tmp_path) as log:
        os.write(2, b"[liblsl] a line\n")
    assert log.read_bytes() == b"[liblsl] a line\n"
    assert modes(tmp_path) == {"lsl.log": 0o666 & ~mask}
