"""Where a session's software came from: the git commit (when running from a checkout), the
versions of the key packages, every phase kind, controller type and device kind (hand driver,
force sensor) the run uses with the distribution it came from, the Python and the OS. Stored
in every manifest and printed by ``handshake doctor``, so a result can be traced to the code
that produced it."""

from __future__ import annotations

import inspect
import json
import platform
import subprocess
import sys
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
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


def checkout_of(path: Path) -> Path | None:
    """The git checkout holding ``path`` (a clone's or a worktree's root), or None."""
    for folder in [path, *path.parents]:
        if (folder / ".git").exists():
            return folder
    return None


def distribution_source(name: str, version: str, module_file: str | None) -> dict[str, Any]:
    """``{"distribution", "version", "editable", "url"?, "loaded_from"?, "git"?}``: what pip
    recorded of the distribution (``direct_url.json``: an editable install and its folder),
    the file its code was loaded from, and the commit of the checkout holding that file when
    it is not an installed copy."""
    out: dict[str, Any] = {"distribution": name, "version": version, "editable": False}
    try:
        raw = metadata.distribution(name).read_text("direct_url.json")
    except metadata.PackageNotFoundError:
        raw = None
    direct = json.loads(raw) if raw else {}
    out["editable"] = bool(direct.get("dir_info", {}).get("editable", False))
    if direct.get("url"):
        out["url"] = direct["url"]
    if module_file:
        out["loaded_from"] = module_file
        folder = Path(module_file).resolve().parent
        installed = {"site-packages", "dist-packages"} & set(folder.parts)
        checkout = None if installed else checkout_of(folder)  # a venv may sit in a clone
        if checkout is not None:
            out["git"] = _commit_of(checkout)
    return out


def plugins_used(protocol: Any, reg: Any) -> list[dict[str, Any]]:
    """Every phase kind and controller type ``protocol`` uses, built-in or a plug-in's, each
    with its distribution (``distribution_source``), in the protocol's order."""
    versions = {(e.what, e.name): (e.package, e.version) for e in reg.entries()}
    used: list[dict[str, Any]] = []
    for kind in {k.name: k for k in protocol.kinds}.values():  # resolved when it was built
        used.append({"role": "phase kind", "name": kind.name, **distribution_source(
            kind.package, kind.version, _source_file(type(kind)))})
    for ctype in dict.fromkeys(c.type for c in protocol.controllers.values()):
        package, version = versions[("controller type", ctype)]
        used.append({"role": "controller type", "name": ctype, **distribution_source(
            package, version, _source_file(reg.controllers[ctype].build))})
    return used


def devices_used(protocol: Any) -> list[dict[str, Any]]:
    """The hand driver and force sensor the run's rig names, each with its distribution
    (``distribution_source``), as :func:`plugins_used` gives phase kinds."""
    from orchestrator.devices import HAND_WHAT, SENSOR_WHAT, device_registry
    from orchestrator.devices.chosen import rig_devices

    reg, d = device_registry(), rig_devices(protocol)
    used: list[dict[str, Any]] = []
    for what, name, kinds in ((HAND_WHAT, d.hand_kind, reg.hands),
                              (SENSOR_WHAT, d.sensor_kind, reg.sensors)):
        kind = kinds.get(name)
        if kind is None:
            continue
        package, version = reg.source(what, name)
        used.append({"role": what, "name": name, **distribution_source(
            package, version, _source_file(kind.open))})
    return used


@lru_cache(maxsize=16)
def _commit_of(checkout: Path) -> dict[str, Any] | None:
    return git_commit(checkout)  # once per checkout and process: most entries share one


def _source_file(obj: Any) -> str | None:
    try:
        return inspect.getfile(obj)
    except (TypeError, OSError):
        return None


def collect(protocol: Any = None) -> dict[str, Any]:
    """Everything above, for the manifest (``plugins`` when the protocol is given)."""
    u = platform.uname()
    extra: dict[str, Any] = {}
    if protocol is not None:
        extra["plugins"] = plugins_used(protocol, protocol.plugins) + devices_used(protocol)
    packages = package_versions()
    for entry in extra.get("plugins", ()):  # the plug-ins' own distributions, named too
        packages.setdefault(entry["distribution"], entry["version"])
    return {
        "git": git_commit(),
        "packages": packages,
        **extra,
        "python": {"version": platform.python_version(),
                   "implementation": platform.python_implementation(),
                   "executable": sys.executable},
        "os": {"system": u.system, "release": u.release, "version": u.version,
               "machine": u.machine, "distribution": os_release()},
    }
