"""Modules stay small: no Python file the repository tracks is over 600 lines (the house rule
in docs/architecture.md), so a growing module is split before it becomes two jobs in one."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LIMIT = 600


def _tracked_python_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "*.py"], cwd=ROOT, capture_output=True,
                             text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: cannot list the tracked files")
    return [ROOT / line for line in out.splitlines() if line]


def test_no_python_file_is_over_600_lines() -> None:
    files = _tracked_python_files()
    assert len(files) > 100  # the listing worked
    over = {str(p.relative_to(ROOT)): n for p in files
            if p.is_file() and (n := len(p.read_text().splitlines())) > LIMIT}
    assert over == {}, f"split these modules (over {LIMIT} lines): {over}"
