"""The manifest records where the software came from: the git commit (from a checkout), the key
packages' versions, the Python version and the OS."""

from __future__ import annotations

import json
import platform
import subprocess
from importlib import metadata
from pathlib import Path

import numpy

from orchestrator import provenance
from orchestrator.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_manifest_records_commit_packages_python_and_os(tmp_path, capsys):
    code = main(["dry-run", str(ROOT / "protocols/calibrate_q0.yaml"), "--participant", "pv01",
                 "--sessions", str(tmp_path), "--quiet"])
    assert code == 0
    session = Path(capsys.readouterr().out.strip().splitlines()[-1])
    p = json.loads((session / "manifest.json").read_text())["provenance"]
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                          text=True)
    if head.returncode == 0:
        assert p["git"]["commit"] == head.stdout.strip()
        assert isinstance(p["git"]["dirty"], bool)
    assert p["packages"]["numpy"] == numpy.__version__
    assert p["packages"]["transitions"] == metadata.version("transitions")
    assert p["python"]["version"] == platform.python_version()
    assert p["os"]["system"] == platform.system()
    assert p["os"]["release"] == platform.release()


def test_no_commit_outside_a_checkout(tmp_path):
    assert provenance.git_commit(tmp_path) is None


def test_os_release_reads_pretty_name(tmp_path):
    f = tmp_path / "os-release"
    f.write_text('NAME="Debian GNU/Linux"\nPRETTY_NAME="Debian GNU/Linux 12 (bookworm)"\n')
    assert provenance.os_release(f) == "Debian GNU/Linux 12 (bookworm)"
    assert provenance.os_release(tmp_path / "none") is None
