"""The protocols and data that ship with handshake, read with ``importlib.resources`` so an
installed wheel finds them wherever it runs.

One source of truth: ``orchestrator/shipped/protocols`` is a link to the checkout's top-level
``protocols/`` folder, and the wheel packs what the link points at
(``[tool.setuptools.package-data]``; ``tests/test_shipped_protocols.py`` checks the wheel's
copy byte for byte). A lab's own drafts in ``protocols/local/`` are never shipped. The rig
profiles in ``rigs/`` (the simulated rig dry runs use) ship the same way, through the link
``orchestrator/shipped/rigs``.
"""

from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

SUFFIX = ".yaml"


def folder() -> Traversable:
    """The shipped ``protocols`` folder."""
    return resources.files(__name__) / "protocols"


def protocol_names() -> list[str]:
    """The shipped protocols' names (file names without ``.yaml``), sorted."""
    return sorted(f.name[: -len(SUFFIX)] for f in folder().iterdir()
                  if f.is_file() and f.name.endswith(SUFFIX))


def as_path(item: Traversable) -> Path:
    """A shipped file as a path on disk (a wheel installed by pip is always unpacked)."""
    return Path(str(item))


def protocol_path(name: str) -> Path | None:
    """The shipped protocol called ``name`` (``user_study`` or ``user_study.yaml``), or None."""
    stem = name[: -len(SUFFIX)] if name.endswith(SUFFIX) else name
    if stem not in protocol_names():
        return None
    return as_path(folder() / f"{stem}{SUFFIX}")


def resolve(arg: str | Path) -> Path:
    """A protocol argument as a file: the path when it exists, else a shipped protocol when
    ``arg`` is a bare name (no folder) that names one, else the path unchanged (so the
    reader's own 'cannot read' message says what was given)."""
    path = Path(arg)
    if path.exists() or len(path.parts) != 1:
        return path
    return protocol_path(str(arg)) or path


def population_path() -> Path:
    """The shipped population of simulated participants (``simulation/population.yaml``)."""
    return as_path(folder() / "simulation" / "population.yaml")


def rig_names() -> list[str]:
    """The shipped rig profiles' names (``sim``, ...), sorted."""
    folder = resources.files(__name__) / "rigs"
    return sorted(f.name[: -len(SUFFIX)] for f in folder.iterdir()
                  if f.is_file() and f.name.endswith(SUFFIX))


def rig_name_of(path: Path) -> str | None:
    """The name of the shipped rig profile at ``path``, or None for any other file."""
    found = rig_path(path.name) if path.name.endswith(SUFFIX) else None
    try:
        return path.name[: -len(SUFFIX)] if found and found.samefile(path) else None
    except OSError:
        return None


def missing_hint(path: str | Path) -> str:
    """For a missing ``rigs/sim.yaml``-like path whose file name is a shipped rig's or
    protocol's: ``; the shipped rig 'sim' is named by its name alone: sim`` (an installed
    wheel has no ``rigs/`` or ``protocols/`` folder, only the names); else ``""``."""
    name = Path(path).name
    stem = name[: -len(SUFFIX)] if name.endswith(SUFFIX) else name
    if Path(path).exists() or len(Path(path).parts) == 1:
        return ""
    what = ("rig" if stem in rig_names() else "protocol" if stem in protocol_names()
            else None)
    return f"; for the shipped {what} '{stem}', give its name alone: {stem}" if what else ""


def rig_path(name: str = "sim") -> Path | None:
    """The shipped rig profile called ``name`` (``sim`` or ``sim.yaml``), or None."""
    stem = name[: -len(SUFFIX)] if name.endswith(SUFFIX) else name
    if stem not in rig_names():
        return None
    return as_path(resources.files(__name__) / "rigs" / f"{stem}{SUFFIX}")
