"""The device registry: the hand drivers and force-sensor drivers a rig can name.

Built-ins first (``softhand``, ``fsr_board``), then every package's ``handshake.hands`` and
``handshake.sensors`` entry points (read with ``importlib.metadata``, as the phase registry
does). A plug-in that fails to import, names its entry point unlike its kind, needs a newer
API or is not a well-formed kind is refused with a
:class:`~orchestrator.protocol.registry.PluginError` naming its package; the commands that
open devices build this registry first, so that happens before any port opens.
docs/devices.md says how to write a device package.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from functools import lru_cache
from typing import Any

from orchestrator import __version__
from orchestrator.api import Emulator, HandKind, Param, SensorKind
from orchestrator.protocol.registry import (
    CORE_PACKAGE,
    HAND_GROUP,
    SENSOR_GROUP,
    Entry,
    PluginError,
    _check_api,
    _entry_points,
    _load,
)

BUILTIN_HAND_MODULES = ("orchestrator.devices.softhand", "orchestrator.devices.softhand2")
BUILTIN_SENSOR_MODULES = ("orchestrator.devices.fsr_board",)
HAND_WHAT = "hand driver"
SENSOR_WHAT = "force sensor"
_NAME = re.compile(r"^[a-z][a-z0-9_]{0,63}$")
_SETTING = re.compile(r"^[a-z][a-z0-9_]{0,63}$")


class DeviceRegistry:
    """The registered hand and force-sensor kinds, by name."""

    def __init__(self) -> None:
        self.hands: dict[str, HandKind] = {}
        self.sensors: dict[str, SensorKind] = {}
        self._source: dict[tuple[str, str], tuple[str, str]] = {}

    def hand(self, name: str) -> HandKind:
        """The hand kind called ``name``; KeyError naming the known ones."""
        if name not in self.hands:
            raise KeyError(f"no hand driver {name!r}; allowed: {', '.join(self.hands)}")
        return self.hands[name]

    def sensor(self, name: str) -> SensorKind:
        """The force-sensor kind called ``name``; KeyError naming the known ones."""
        if name not in self.sensors:
            raise KeyError(f"no force sensor {name!r}; allowed: {', '.join(self.sensors)}")
        return self.sensors[name]

    def package(self, what: str, name: str) -> str:
        """The package that registered the ``what`` (hand driver / force sensor) ``name``."""
        return self._source[(what, name)][0]

    def source(self, what: str, name: str) -> tuple[str, str]:
        """``(package, version)`` that registered the ``what`` ``name`` (KeyError if none)."""
        return self._source[(what, name)]

    def entries(self) -> list[Entry]:
        """What is installed, built-ins first (lines of ``handshake plugins``)."""
        out = []
        for what, kinds in ((HAND_WHAT, self.hands), (SENSOR_WHAT, self.sensors)):
            for kind in kinds.values():
                package, version = self._source[(what, kind.name)]
                out.append(Entry(kind.name, what, package, version, kind.description))
        return out

    # -- adding --------------------------------------------------------------------------
    def add_hand(self, kind: Any, package: str, version: str) -> None:
        """Check and register one hand kind."""
        if not isinstance(kind, HandKind):
            raise PluginError(package, f"{kind!r} is not a HandKind; allowed: an "
                              "orchestrator.api.HandKind")
        self._check(kind, HAND_WHAT, self.hands, package)
        for field in ("open", "guardian_open"):
            _callable(package, HAND_WHAT, kind.name, field, getattr(kind, field))
        if not isinstance(kind.motors, int) or kind.motors < 1:
            raise PluginError(package, f"hand driver '{kind.name}': motors={kind.motors!r}; "
                              "allowed: a whole number of at least 1")
        self.hands[kind.name] = kind
        self._source[(HAND_WHAT, kind.name)] = (package, version)

    def add_sensor(self, kind: Any, package: str, version: str) -> None:
        """Check and register one force-sensor kind."""
        if not isinstance(kind, SensorKind):
            raise PluginError(package, f"{kind!r} is not a SensorKind; allowed: an "
                              "orchestrator.api.SensorKind")
        self._check(kind, SENSOR_WHAT, self.sensors, package)
        for field in ("open", "model", "channels"):
            _callable(package, SENSOR_WHAT, kind.name, field, getattr(kind, field))
        if kind.rate_hz is not None:
            _callable(package, SENSOR_WHAT, kind.name, "rate_hz", kind.rate_hz)
        if kind.reports not in ("counts", "newtons"):
            raise PluginError(package, f"force sensor '{kind.name}': reports={kind.reports!r}; "
                              "allowed: 'counts' or 'newtons'")
        _check_params(package, f"force sensor '{kind.name}' model_params", kind.model_params)
        self.sensors[kind.name] = kind
        self._source[(SENSOR_WHAT, kind.name)] = (package, version)

    def _check(self, kind: HandKind | SensorKind, what: str, known: dict[str, Any],
               package: str) -> None:
        if not isinstance(kind.name, str) or not _NAME.match(kind.name):
            raise PluginError(package, f"{what} name {kind.name!r} is not allowed; allowed: "
                              "lower-case letters, digits and '_', starting with a letter")
        if kind.name in known:
            other = self._source[(what, kind.name)][0]
            raise PluginError(package, f"{what} '{kind.name}' is already defined by "
                              f"'{other}'; allowed: a name no other package uses")
        _check_api(package, f"{what} '{kind.name}'", kind.requires_api)
        emu = kind.emulator
        if not isinstance(emu, Emulator) or not callable(emu.register) or not callable(
                emu.sim_url) or not all(isinstance(a, str) for a in emu.command):
            raise PluginError(package, f"{what} '{kind.name}': emulator {emu!r} is not an "
                              "orchestrator.api.Emulator with register() and sim_url()")
        _check_params(package, f"{what} '{kind.name}' settings", kind.settings)


def _callable(package: str, what: str, name: str, field: str, value: object) -> None:
    if not callable(value):
        raise PluginError(package, f"{what} '{name}': {field} is {value!r}, not a function")


def _check_params(package: str, what: str, params: object) -> None:
    if not isinstance(params, tuple) or not all(isinstance(p, Param) for p in params):
        raise PluginError(package, f"{what}: {params!r}; allowed: a tuple of "
                          "orchestrator.api.Param")
    names = [p.name for p in params]
    bad = [n for n in names if not _SETTING.match(n)]
    if bad or len(set(names)) != len(names):
        raise PluginError(package, f"{what}: names {names!r}; allowed: each Param with its own "
                          "name= (lower-case letters, digits and '_')")


def build_device_registry(entry_points: bool = True) -> DeviceRegistry:
    """A registry of the built-in devices and (by default) every installed device plug-in."""
    reg = DeviceRegistry()
    adders: tuple[tuple[tuple[str, ...], str, Callable[[Any, str, str], None]], ...] = (
        (BUILTIN_HAND_MODULES, HAND_GROUP, reg.add_hand),
        (BUILTIN_SENSOR_MODULES, SENSOR_GROUP, reg.add_sensor))
    for modules, _group, add in adders:
        for module in modules:
            add(importlib.import_module(module).KIND, CORE_PACKAGE, __version__)
    if entry_points:
        for _modules, group, add in adders:
            for ep in _entry_points(group):
                add(*_load(ep))
    return reg


@lru_cache(maxsize=1)
def device_registry() -> DeviceRegistry:
    """The process's device registry, built on first use."""
    return build_device_registry()
