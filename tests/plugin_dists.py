"""Installed plug-ins without pip: a folder on PYTHONPATH holding a distribution's metadata
(``NAME-VERSION.dist-info`` with ``entry_points.txt``) and its modules, which is exactly what
``importlib.metadata`` reads for an installed package."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "force_matching"


def make_dist(root: Path, name: str, entry_points: dict[str, dict[str, str]],
              modules: dict[str, str] | None = None, version: str = "1.0") -> Path:
    """Write distribution ``name`` into ``root`` (a folder to put on PYTHONPATH)."""
    info = root / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    lines = []
    for group, eps in entry_points.items():
        lines.append(f"[{group}]")
        lines += [f"{k} = {v}" for k, v in eps.items()]
    (info / "entry_points.txt").write_text("\n".join(lines) + "\n")
    for filename, source in (modules or {}).items():
        (root / filename).write_text(source)
    return root


def hostile_site(root: Path, dist: str, kind: str, module: str, version: str) -> Path:
    """A site holding the hostile controller (``hostile-lab``, type ``hostile``) and the
    hostile kind ``kind`` of distribution ``dist``, from ``tests/data/plugins/MODULE.py``."""
    plugins = ROOT / "tests" / "data" / "plugins"
    make_dist(root, "hostile-lab",
              {"handshake.controllers": {"hostile": "hostile_controller:HOSTILE"}},
              {"hostile_controller.py": (plugins / "hostile_controller.py").read_text()})
    return make_dist(root, dist, {"handshake.phases": {kind: f"{module}:KIND"}},
                     {f"{module}.py": (plugins / f"{module}.py").read_text()}, version=version)


def handshake(args: list[str], pythonpath: Path | None = None, cwd: Path = ROOT,
              timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """Run the ``handshake`` command in a fresh interpreter (so entry points are read anew)."""
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(pythonpath), env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-m", "orchestrator", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=timeout, check=False)


def ensure_example_installed() -> None:
    """Install examples/force_matching into this environment (editable) unless it is."""
    from importlib import metadata

    try:
        metadata.distribution("handshake-force-matching")
        return
    except metadata.PackageNotFoundError:
        pass
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "-e",
                    str(EXAMPLE)], check=True, capture_output=True)
