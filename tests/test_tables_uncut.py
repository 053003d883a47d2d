"""Tables printed into a file or a pipe are printed whole: rich assumed 80 columns there and
cut them (``controll…``, ``calibrat…``)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from orchestrator.cli import main
from tests.study_helpers import make_study

ROOT = Path(__file__).resolve().parent.parent


def test_a_schedule_printed_into_a_pipe_is_not_cut() -> None:
    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
    out = subprocess.run([sys.executable, "-m", "orchestrator", "schedule",
                          str(ROOT / "protocols" / "full_study.yaml"), "--participant", "P01"],
                         capture_output=True, text=True, env=env, check=True).stdout
    assert "…" not in out
    for word in ("controller", "repetition", "calibrate_q0", "delay_preference"):
        assert word in out


def test_study_status_into_a_file_keeps_long_paths_and_ids_whole(tmp_path: Path, capsys,
                                                                 monkeypatch) -> None:
    monkeypatch.delenv("COLUMNS", raising=False)
    deep = tmp_path / ("a-rather-long-folder-name-for-a-study-" * 3)
    deep.mkdir()
    folder, _protocol = make_study(deep, 2, "--prefix", "participant-with-a-long-id-")
    capsys.readouterr()
    assert main(["study", "status", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "…" not in out
    assert "participant-with-a-long-id-01" in out and str(folder) in out


def test_columns_still_sets_the_width(monkeypatch) -> None:
    from orchestrator.operator.table_console import table_console

    monkeypatch.setenv("COLUMNS", "70")
    assert table_console().width == 70
    monkeypatch.delenv("COLUMNS")
    assert table_console().width > 1000
