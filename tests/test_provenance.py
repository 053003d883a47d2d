"""The manifest records where the software came from: the git commit (from a checkout), the key
packages' versions, the Python version and the OS."""

from __future__ import annotations

import json
import platform
import subprocess
from importlib import metadata
from pathlib import Path

import numpy

from orchestrator.cli import main
from orchestrator.recording import provenance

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


def test_the_manifest_names_every_kind_and_controller_type_used_with_its_distribution(
    tmp_path: Path,
) -> None:
    from tests.plugin_dists import handshake, make_dist

    site = tmp_path / "site"
    source = (ROOT / "tests/data/plugins/hostile_controller.py").read_text()
    make_dist(site, "hostile-lab",
              {"handshake.controllers": {"hostile": "hostile_controller:HOSTILE"}},
              {"hostile_controller.py": source}, version="3.1")
    # pip's record of an editable install: the folder it points at is a checkout of its own
    (site / "hostile_lab-3.1.dist-info" / "direct_url.json").write_text(json.dumps(
        {"dir_info": {"editable": True}, "url": site.as_uri()}))
    git = ["git", "-C", str(site), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-qm", "lab code"], check=True)
    commit = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True,
                            check=True).stdout.strip()
    protocol = tmp_path / "p.yaml"
    protocol.write_text("name: p\ncontrollers:\n  H: {type: hostile, behaviour: nan}\n"
                        "  C4: {preset: C4}\nphases:\n"
                        "  - {kind: calibrate_q0, mode: hand_size, hand_size: 3}\n"
                        "  - {kind: user_study, controllers: [H, C4], repetitions: 1}\n")
    proc = handshake(["dry-run", str(protocol), "--participant", "pv02", "--sessions",
                      str(tmp_path / "s"), "--quiet"], pythonpath=site)
    session = Path(proc.stdout.strip().splitlines()[-1])
    used = json.loads((session / "manifest.json").read_text())["provenance"]["plugins"]
    assert [(u["role"], u["name"], u["distribution"]) for u in used] == [
        ("phase kind", "calibrate_q0", "handshake-orchestrator"),
        ("phase kind", "user_study", "handshake-orchestrator"),
        ("controller type", "hostile", "hostile-lab"),
        ("controller type", "preset", "handshake-orchestrator"),
        ("hand driver", "softhand", "handshake-orchestrator"),
        ("force sensor", "fsr_board", "handshake-orchestrator")]
    lab = used[2]
    assert lab["version"] == "3.1" and lab["editable"] is True and lab["url"] == site.as_uri()
    assert lab["loaded_from"] == str(site / "hostile_controller.py")
    assert lab["git"]["commit"] == commit and lab["git"]["dirty"] is False
    core = used[0]
    assert core["version"] == metadata.version("handshake-orchestrator")
    assert core["loaded_from"] == str(ROOT / "orchestrator" / "phases" / "calibrate_q0.py")


def test_a_distribution_installed_from_a_wheel_is_not_editable_and_has_no_commit(
    tmp_path: Path,
) -> None:
    source = provenance.distribution_source("numpy", numpy.__version__, numpy.__file__)
    assert source["editable"] is False and "git" not in source
    assert source["loaded_from"] == numpy.__file__
