"""The original ROS rig's folder tree: which file belongs to which experiment.

``<folder>/id_<participant>_n<k>.csv`` under a controller folder (``1``..``5``, mapped to
C1..C5 or by ``--controller-map``) are user-study trials; ``delays/id_*.csv`` are the
delay-preference test; ``find_q0.csv`` is the q0 search. Anything else is skipped, with why.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

LEGACY_NAME = re.compile(r"^id_(?P<participant>.+)_n(?P<rep>\d+)\.csv$")
DEFAULT_CONTROLLER_MAP = {str(k): f"C{k}" for k in range(1, 6)}
DELAY_FOLDER = "delays"
Q0_SEARCH_NAME = "find_q0.csv"

# the experiments of an original-rig tree, as the report names them
TRIALS = "user-study trials"
DELAY_TEST = "delay-preference test"
Q0_SEARCH = "q0 search"
EXPERIMENTS = (TRIALS, DELAY_TEST, Q0_SEARCH)


#: what an original-rig report says of the folders (the hints that name --controller-map live
#: here: only an original-rig tree has folders to map)
MAPPING_HINT = ("almost the same: if the thesis's C2 and C3 are meant, check the "
                "folder-to-controller mapping (--controller-map)")


def mapping_sentence(controller_map: dict[str, str]) -> str:
    """The report's line on how the folders map to controllers."""
    cmap = ", ".join(f"{k}={v}" for k, v in controller_map.items())
    return f"Original-rig recordings; folders map to controllers as {cmap} (`--controller-map`)."


def parse_controller_map(text: str) -> dict[str, str]:
    """``1=C1,2=C2`` -> {"1": "C1", "2": "C2"}; ValueError saying what is wrong."""
    out: dict[str, str] = {}
    for item in (i.strip() for i in text.split(",")):
        folder, sep, label = (s.strip() for s in item.partition("="))
        if not sep or not folder or not label:
            raise ValueError(f"--controller-map wants FOLDER=CONTROLLER pairs separated by "
                             f"commas (e.g. 1=C1,2=C2), got {item!r}")
        if folder in out:
            raise ValueError(f"--controller-map names folder {folder!r} twice")
        out[folder] = label
    return out


@dataclass
class Inventory:
    """The files of an original-rig tree sorted into experiments."""

    controller_map: dict[str, str]
    trials: list[tuple[Path, str]] = field(default_factory=list)  # (file, controller)
    delays: list[Path] = field(default_factory=list)
    q0_search: list[Path] = field(default_factory=list)
    skipped: list[tuple[Path, str]] = field(default_factory=list)


def is_legacy_file(path: Path) -> bool:
    """A name the original rig wrote (a trial, a delay-test file, or the q0 search)."""
    return bool(LEGACY_NAME.match(path.name)) or path.name == Q0_SEARCH_NAME


def classify(files: list[Path], controller_map: dict[str, str]) -> Inventory:
    """Sort ``files`` (every file found) into the experiments; the rest is skipped."""
    inv = Inventory(dict(controller_map))
    for f in files:
        folder = f.parent.name
        if f.name == Q0_SEARCH_NAME:
            inv.q0_search.append(f)
        elif not LEGACY_NAME.match(f.name):
            inv.skipped.append((f, "not an original-rig file name (id_<participant>_n<k>.csv, "
                                   f"{Q0_SEARCH_NAME})"))
        elif folder == DELAY_FOLDER:
            inv.delays.append(f)
        elif folder in controller_map:
            inv.trials.append((f, controller_map[folder]))
        else:
            known = ", ".join(f"{k}={v}" for k, v in controller_map.items())
            inv.skipped.append((f, f"folder {folder!r} is not in the controller map ({known}); "
                                   "add it with --controller-map"))
    return inv
