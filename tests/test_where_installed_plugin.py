"""A plug-in installed from a wheel sits in site-packages, inside the interpreter's (or the
venv's) lib/python3.X: the one-line fault message must still name the plug-in's own line,
not the console script's (as it did before, "at handshake:8 in <module>")."""

from __future__ import annotations

import sysconfig
from pathlib import Path

from orchestrator.control.where import raised_at


def _raise_from(filename: str, module: str) -> BaseException:
    code = compile("def step():\n    raise RuntimeError('boom')\n", filename, "exec")
    scope: dict[str, object] = {"__name__": module}
    exec(code, scope)
    try:
        scope["step"]()  # type: ignore[operator]
    except RuntimeError as exc:
        return exc
    raise AssertionError("step did not raise")


def test_a_plugin_in_site_packages_is_named_by_its_own_line() -> None:
    site_packages = Path(sysconfig.get_path("purelib"))
    exc = _raise_from(str(site_packages / "lab_plugin" / "controller.py"), "lab_plugin.controller")
    assert raised_at(exc) == "lab_plugin/controller.py:2 in step"


def test_the_standard_library_is_still_skipped() -> None:
    stdlib = Path(sysconfig.get_path("stdlib"))
    exc = _raise_from(str(stdlib / "fake_stdlib_module.py"), "fake_stdlib_module")
    assert "fake_stdlib_module" not in raised_at(exc)
