"""Where a session's software came from: the git commit (when running from a checkout), the
versions of the key packages, the Python and the OS. Stored in every manifest and printed by
``handshake doctor``, so a result can be traced to the code that produced it."""

from __future__ import annotations

import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DISTRIBUTION = "handshake-orchestrator"
KEY_PACKAGES = ("transitions", "pyserial", "numpy", "pyyaml", "rich", "scipy", "matplotlib",
                "jsonschema", "graphviz", "pandas", "statsmodels", "pylsl", "mcap")
GIT_TIMEOUT_S = 3.0


def git_commit(root: Path = ROOT) -> dict[str, Any] | None:
    """``{"commit", "dirty", "root"}`` of the checkout holding this code, or None (installed
    from a wheel, or git missing)."""
    if not (root / ".git").exists():  # a directory in a clone, a file in a worktree
        return None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=GIT_TIMEOUT_S)
        if head.returncode != 0:
            return None
        status = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                 "--untracked-files=no"], capture_output=True, text=True,
                                timeout=GIT_TIMEOUT_S)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return {"commit": head.stdout.strip(), "dirty": bool(status.stdout.strip()),
            "root": str(root)}


def package_versions(names: tuple[str, ...] = KEY_PACKAGES) -> dict[str, str]:
    """Installed version of each key package (the missing ones are left out)."""
    out = {}
    for name in (DISTRIBUTION, *names):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def os_release(path: str | Path = "/etc/os-release") -> str | None:
    """The distribution's PRETTY_NAME, when it says."""
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith("PRETTY_NAME="):
                return line.split("=", 1)[1].strip().strip('"')
    except OSError:
        pass
    return None


def collect() -> dict[str, Any]:
    """Everything above, for the manifest."""
    u = platform.uname()
    return {
        "git": git_commit(),
        "packages": package_versions(),
        "python": {"version": platform.python_version(),
                   "implementation": platform.python_implementation(),
                   "executable": sys.executable},
        "os": {"system": u.system, "release": u.release, "version": u.version,
               "machine": u.machine, "distribution": os_release()},
    }
