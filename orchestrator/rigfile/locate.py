"""Which rig profile a command uses: ``--rig FILE``, else the ``HANDSHAKE_RIG`` environment
variable, else (for commands that may drive the real rig) ``./rig.yaml``, then
``$XDG_CONFIG_HOME/handshake/rig.yaml`` (``~/.config/handshake/rig.yaml``), else the shipped
simulated rig ``rigs/sim.yaml``. Dry runs skip the two default files: they simulate the
devices, and a lab's real profile is given to them on purpose (``--rig``) or not at all."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from orchestrator import shipped
from orchestrator.core.errors import LaunchError
from orchestrator.rigfile.profile import RigError, RigProfile, load_rig

ENV = "HANDSHAKE_RIG"
LOCAL = Path("rig.yaml")


def user_rig() -> Path:
    """``$XDG_CONFIG_HOME/handshake/rig.yaml`` (``~/.config/handshake/rig.yaml``)."""
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "handshake" / "rig.yaml"


@dataclass(frozen=True, slots=True)
class Choice:
    """The profile a command uses and why (``how``: the option, the variable or the file)."""

    path: Path
    shown: str
    how: str


def sim_rig() -> Choice:
    path = shipped.rig_path("sim")
    if path is None:  # a broken install: the package data is missing
        raise LaunchError("the shipped simulated rig 'sim' is missing from the "
                          "installation; reinstall handshake, or pass --rig FILE")
    return Choice(path, "rigs/sim.yaml", "the shipped simulated rig")


def _given(arg: str, how: str) -> Choice:
    path = Path(arg).expanduser()
    if not path.exists() and len(path.parts) == 1:  # a bare name: a shipped profile
        found = shipped.rig_path(arg)
        if found is not None:  # shown as in manifests; messages say "the shipped rig 'sim'"
            return Choice(found, f"rigs/{found.name}", how)
    return Choice(path, str(arg), how)


def choose(arg: str | None, *, real: bool) -> Choice:
    """The rig profile for a command; ``real``: the command may drive the real rig (run,
    validate, rig show, calibrate), so the two default files are looked for."""
    if arg:
        return _given(arg, "--rig")
    env = os.environ.get(ENV)
    if env:
        return _given(env, ENV)
    if real:
        for path in (LOCAL, user_rig()):
            if path.is_file():
                return Choice(path, str(path), "the default location")
    return sim_rig()


def load_chosen(choice: Choice) -> RigProfile:
    """The chosen profile, or LaunchError (exit 2) with every problem, one per line."""
    try:
        return load_rig(choice.path, shown=choice.shown)
    except RigError as exc:
        raise LaunchError("\n".join(str(p) for p in exc.problems)) from None


def rig_for(arg: str | None, *, real: bool) -> RigProfile:
    """Choose and load in one step (commands call this before any port opens)."""
    return load_chosen(choose(arg, real=real))
