"""The one registry of experiment kinds and controller types that everything else reads.

Built-ins first (the six experiments of the thesis, the controller presets, the family and P),
then every package's ``handshake.phases`` and ``handshake.controllers`` entry points (read with
``importlib.metadata``). A plug-in that fails to import, takes a name already taken, brings a
schema that is not valid JSON Schema, or a handler without the methods a trial needs is
refused with a :class:`PluginError` naming its package — before any protocol is read and so
before any port opens. docs/plugins.md says how to write one.
"""

from __future__ import annotations

import difflib
import importlib
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import lru_cache
from importlib import metadata
from typing import Any, TypeVar

from jsonschema import Draft202012Validator
from jsonschema.exceptions import SchemaError

from orchestrator import __version__
from orchestrator.api import API_VERSION, PhaseKind, TrialHandler
from orchestrator.api.params import schema_of, to_json
from orchestrator.api.roles import role_problems
from orchestrator.control.controllers import BUILTIN_TYPES, ControllerType

T = TypeVar("T")

PHASE_GROUP = "handshake.phases"
CONTROLLER_GROUP = "handshake.controllers"
HAND_GROUP = "handshake.hands"  # read by orchestrator.devices
SENSOR_GROUP = "handshake.sensors"
GROUPS = (PHASE_GROUP, CONTROLLER_GROUP, HAND_GROUP, SENSOR_GROUP)
CORE_PACKAGE = "handshake-orchestrator"
# the built-in experiment kinds, one module each (order: the thesis's)
BUILTIN_PHASE_MODULES = (
    "orchestrator.phases.calibrate_q0",
    "orchestrator.phases.step",
    "orchestrator.phases.pseudorandom",
    "orchestrator.phases.delay_preference",
    "orchestrator.phases.fsr_calibration",
    "orchestrator.phases.user_study",
)
HANDLER_METHODS = ("start", "on_tick", "on_event", "extra", "status")
_KIND_NAME = re.compile(r"^[a-z][a-z0-9_]{0,63}$")
_TYPE_NAME = re.compile(r"^[a-z][a-z0-9_]{0,63}$")


class PluginError(Exception):
    """A plug-in was refused; the message names the package and says what is wrong."""

    def __init__(self, package: str, message: str, version: str = "") -> None:
        super().__init__(f"plug-in package '{package}'{' ' + version if version else ''}: "
                         f"{message}")
        self.package = package
        self.version = version


@dataclass(frozen=True)
class Entry:
    """One line of ``handshake plugins``."""

    name: str
    what: str  # "phase kind" or "controller type"
    package: str
    version: str
    description: str


class Registry:
    """The registered phase kinds and controller types, by name."""

    def __init__(self) -> None:
        self.phases: dict[str, PhaseKind] = {}
        self.controllers: dict[str, ControllerType] = {}
        self._controller_source: dict[str, tuple[str, str]] = {}

    def phase(self, name: str) -> PhaseKind:
        """The kind called ``name`` (KeyError if none)."""
        return self.phases[name]

    def has_questionnaire(self, kind: object) -> bool:
        """Whether ``kind`` (a name, maybe read from a file) is a kind with a questionnaire."""
        known = self.phases.get(kind) if isinstance(kind, str) else None
        return bool(known is not None and known.roles.questionnaire)

    def counterbalanced(self, kind: object) -> bool:
        """Whether ``kind`` (a name, maybe read from a file) declares the conditions a study
        counterbalances (``Roles.conditions``)."""
        known = self.phases.get(kind) if isinstance(kind, str) else None
        return bool(known is not None and known.roles.conditions)

    def calibrates_q0(self, kind: object) -> bool:
        """Whether ``kind`` (a name, maybe read from a file) calibrates q0."""
        known = self.phases.get(kind) if isinstance(kind, str) else None
        return bool(known is not None and known.roles.q0 == "provides")

    def kinds(self, role: str | None = None) -> tuple[str, ...]:
        """Every kind's name, or those whose analysis role is ``role``."""
        return tuple(n for n, k in self.phases.items() if role is None or k.roles.analysis == role)

    def thesis_kind(self, section: str) -> str:
        """The kind that reproduces the thesis's experiment of ``section`` (e.g. "4.2"), the
        first registered (built-ins come first); KeyError if none does."""
        for name, kind in self.phases.items():
            if kind.thesis_section == section:
                return name
        raise KeyError(f"no phase kind reproduces thesis section {section}")

    def controller_package(self, type_name: str) -> str:
        """The package that registered controller type ``type_name``."""
        return self._controller_source[type_name][0]

    def entries(self) -> list[Entry]:
        """What is installed, built-ins first."""
        out = [Entry(k.name, "phase kind", k.package, k.version, k.title)
               for k in self.phases.values()]
        for t in self.controllers.values():
            package, version = self._controller_source[t.name]
            out.append(Entry(t.name, "controller type", package, version, t.description))
        return out

    # -- adding --------------------------------------------------------------------------
    def add_phase(self, kind: Any, package: str, version: str) -> None:
        """Check and register one phase kind (an instance or a subclass of PhaseKind)."""
        if isinstance(kind, type) and issubclass(kind, PhaseKind):
            kind = guarded(package, f"phase kind class {kind.__name__}", kind)
        if not isinstance(kind, PhaseKind):
            raise PluginError(package, f"{kind!r} is not a PhaseKind; allowed: a subclass or "
                              "instance of orchestrator.api.PhaseKind")
        name = getattr(kind, "name", None)
        if not isinstance(name, str) or not _KIND_NAME.match(name):
            raise PluginError(package, f"phase kind name {name!r} is not allowed; allowed: "
                              "lower-case letters, digits and '_', starting with a letter")
        if name in self.phases:
            other = self.phases[name].package
            raise PluginError(package, f"phase kind '{name}' is already defined by '{other}'; "
                              "allowed: a name no other package uses")
        _check_api(package, f"phase kind '{name}'", getattr(kind, "requires_api", None))
        _check_handler(kind, package)
        _check_schema(package, f"phase kind '{name}'",
                      guarded(package, f"phase kind '{name}': properties()", kind.properties))
        for problem in role_problems(name, kind.roles, getattr(kind, "spec", None)):
            raise PluginError(package, f"phase kind '{name}' {problem}")
        _check_declared(kind, package)
        kind.package, kind.version = package, version
        self.phases[name] = kind

    def add_controller(self, ctype: Any, package: str, version: str) -> None:
        """Check and register one controller type."""
        if not isinstance(ctype, ControllerType):
            raise PluginError(package, f"{ctype!r} is not a ControllerType; allowed: an "
                              "orchestrator.control.controllers.ControllerType")
        if not _TYPE_NAME.match(ctype.name):
            raise PluginError(package, f"controller type name {ctype.name!r} is not allowed; "
                              "allowed: lower-case letters, digits and '_'")
        if ctype.name in self.controllers:
            other = self._controller_source[ctype.name][0]
            raise PluginError(package, f"controller type '{ctype.name}' is already defined by "
                              f"'{other}'; allowed: a name no other package uses")
        if not callable(ctype.build):
            raise PluginError(package, f"controller type '{ctype.name}' has no build function")
        _check_api(package, f"controller type '{ctype.name}'", ctype.requires_api)
        _check_schema(package, f"controller type '{ctype.name}'", dict(ctype.properties))
        self.controllers[ctype.name] = ctype
        self._controller_source[ctype.name] = (package, version)


def guarded(package: str, what: str, call: Callable[..., T], *args: Any) -> T:
    """``call(*args)``, with any exception of a plug-in's code turned into its one line."""
    try:
        return call(*args)
    except PluginError:
        raise
    except Exception as exc:  # somebody else's code: any failure is the plug-in's
        raise PluginError(package, f"{what} failed ({type(exc).__name__}: {str(exc)[:160]}); "
                          "fix or uninstall the package") from None


def _check_api(package: str, what: str, required: object) -> None:
    """Refuse a plug-in written against a newer API than this one (same major, higher minor,
    or another major)."""
    if required is None:
        return
    have = tuple(int(x) for x in API_VERSION.split("."))
    try:
        want = tuple(int(x) for x in str(required).split("."))
    except ValueError:
        raise PluginError(package, f"{what} requires API version {required!r}; allowed: a "
                          f"version like '{API_VERSION}'") from None
    if want[:1] != have[:1] or want[1:2] > have[1:2]:
        raise PluginError(package, f"{what} requires handshake API {required}, this handshake "
                          f"has API {API_VERSION}; allowed: a handshake-orchestrator with API "
                          f"{required}, or a release of '{package}' for API {API_VERSION}")


def _check_handler(kind: PhaseKind, package: str) -> None:
    handler = getattr(kind, "handler", None)
    if not (isinstance(handler, type) and issubclass(handler, TrialHandler)):
        raise PluginError(package, f"phase kind '{kind.name}': handler {handler!r} is not a "
                          "TrialHandler subclass")
    missing = [m for m in HANDLER_METHODS if not callable(getattr(handler, m, None))]
    if handler.start is TrialHandler.start:
        missing.append("start")
    if missing:
        raise PluginError(package, f"phase kind '{kind.name}': handler {handler.__name__} lacks "
                          f"{', '.join(sorted(set(missing)))}; allowed: a TrialHandler that "
                          "defines start(t) and returns a control mode")


def _check_declared(kind: PhaseKind, package: str) -> None:
    """Refuse a declared parameter whose range is empty (every value written would be
    refused) or whose default its own range refuses (a phase leaving it out would run it)."""
    what = f"phase kind '{kind.name}'"
    for d in guarded(package, f"{what}: its declared parameters", kind.declared):
        p = d.param
        low = p.above if p.above is not None else p.minimum
        if low is not None and p.maximum is not None and (
                low > p.maximum or (p.above is not None and p.above >= p.maximum)):
            bound = f"above={p.above:g}" if p.above is not None else f"minimum={low:g}"
            raise PluginError(package, f"{what}: parameter '{d.name}' declares an empty range "
                              f"({bound}, maximum={p.maximum:g}); allowed: a lower bound "
                              "below the maximum")
        if d.has_default and d.default is not None:
            value = guarded(package, f"{what}: the default of '{d.name}'", to_json, d.default)
            error = next(iter(Draft202012Validator(schema_of(d)).iter_errors(value)), None)
            if error is not None:
                raise PluginError(package, f"{what}: the default of '{d.name}' ({value!r}) "
                                  f"breaks its own declaration: {error.message[:120]}; "
                                  "allowed: a default the parameter's Param accepts")


def _check_schema(package: str, what: str, properties: dict[str, Any]) -> None:
    try:
        Draft202012Validator.check_schema({"type": "object", "properties": properties})
    except SchemaError as exc:
        where = "/".join(str(p) for p in exc.path) or "the fragment"
        raise PluginError(package, f"{what}: its schema is not valid JSON Schema at {where}: "
                          f"{exc.message[:120]}") from None
    except Exception as exc:  # a fragment that is not even a mapping of mappings
        raise PluginError(package, f"{what}: its schema is not valid JSON Schema "
                          f"({type(exc).__name__}: {str(exc)[:80]})") from None


def _entry_points(group: str) -> Iterable[metadata.EntryPoint]:
    return sorted(metadata.entry_points(group=group),
                  key=lambda ep: (ep.name, ep.dist.name if ep.dist is not None else ""))


def stray_entry_points() -> list[str]:
    """One line per installed entry point in a ``handshake.*`` group that nothing reads (a
    typo such as ``handshake.sensor``), naming its package and the group it may have meant."""
    out: dict[tuple[str, str, str], str] = {}
    for dist in metadata.distributions():
        for ep in dist.entry_points:
            if ep.group.startswith("handshake.") and ep.group not in GROUPS:
                name = dist.metadata["Name"] or "?"
                out.setdefault((name, ep.group, ep.name), _stray(name, ep))
    return [out[k] for k in sorted(out)]


def _stray(package: str, ep: metadata.EntryPoint) -> str:
    close = difflib.get_close_matches(ep.group, GROUPS, n=1)
    meant = f" (did you mean '{close[0]}'?)" if close else ""
    return (f"package '{package}' declares the entry point '{ep.name} = {ep.value}' in the "
            f"group '{ep.group}', which handshake does not read{meant}; allowed groups: "
            f"{', '.join(GROUPS)}")


def _load(ep: metadata.EntryPoint) -> tuple[Any, str, str]:
    package = ep.dist.name if ep.dist is not None else ep.value.split(":")[0]
    version = ep.dist.version if ep.dist is not None else ""
    try:
        obj = ep.load()
    except Exception as exc:  # any import failure of somebody else's code
        raise PluginError(package, f"entry point '{ep.group}: {ep.name} = {ep.value}' failed "
                          f"to import ({type(exc).__name__}: {str(exc)[:120]}); fix or "
                          "uninstall the package") from None
    name = getattr(obj, "name", None)
    if name != ep.name:  # the name in YAML must be the one pip and `handshake plugins` show
        raise PluginError(package, f"entry point '{ep.group}: {ep.name} = {ep.value}' names "
                          f"an object called {name!r}; allowed: the entry point's name equal "
                          f"to the object's name ('{name} = {ep.value}')")
    return obj, package, version


def build_registry(entry_points: bool = True) -> Registry:
    """A registry of the built-ins and (by default) every installed plug-in."""
    reg = Registry()
    for module in BUILTIN_PHASE_MODULES:
        reg.add_phase(importlib.import_module(module).KIND, CORE_PACKAGE, __version__)
    for ctype in BUILTIN_TYPES:
        reg.add_controller(ctype, CORE_PACKAGE, __version__)
    if entry_points:
        for ep in _entry_points(PHASE_GROUP):
            reg.add_phase(*_load(ep))
        for ep in _entry_points(CONTROLLER_GROUP):
            reg.add_controller(*_load(ep))
    return reg


@lru_cache(maxsize=1)
def registry() -> Registry:
    """The process's registry, built on first use: the commands load it once and pass it
    down (the core never calls this; tests/test_registry_passed_in.py checks)."""
    return build_registry()


def or_installed(reg: Registry | None) -> Registry:
    """``reg``, or, for a caller that passes none (a script on a public function's older
    signature), the installed plug-ins' registry."""
    return reg if reg is not None else registry()
