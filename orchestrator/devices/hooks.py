"""Calls into a device kind's own code before a run starts (its ``open``, ``channels``,
``guardian_open``, ``model``, its emulator's ``register`` and ``sim_url``): a raise becomes a
:class:`~orchestrator.protocol.registry.PluginError`, one line naming the package, its version, the
hook and the file:line that raised (``orchestrator.control.where``), so every command
refuses it like any broken plug-in (exit 2) instead of printing a traceback."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from orchestrator.control.where import raised_at
from orchestrator.protocol.registry import PluginError

T = TypeVar("T")


def kind_call(what: str, name: str, hook: str, fn: Callable[..., T], *args: object) -> T:
    """``fn(*args)``, the ``hook`` of the ``what`` (hand driver / force sensor) ``name``."""
    try:
        return fn(*args)
    except PluginError:
        raise
    except Exception as exc:
        raise kind_fault(what, name, hook, exc) from exc


def kind_fault(what: str, name: str, hook: str, exc: BaseException) -> PluginError:
    """The one-line refusal for ``exc`` raised by a device kind's ``hook``."""
    from orchestrator.devices import device_registry

    try:
        package, version = device_registry().source(what, name)
    except KeyError:
        package, version = "?", ""
    return PluginError(package, f"{what} '{name}': {hook} raised {type(exc).__name__} at "
                       f"{raised_at(exc)}: {str(exc)[:120]}; fix or uninstall the package",
                       version=version)
