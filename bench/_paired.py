"""Old code against new on the same small ``study power`` workload, measured in pairs.

The machine is shared, so absolute seconds move with the load; what counts is the ratio of two
measurements taken side by side. ``paired(rev)`` exports ``rev``'s tree (``git archive``) into
a temporary folder, then runs the same ``handshake study power`` once under that tree's code
and once under this checkout's, alternating, ``rounds`` times. Each run reports its own study
time (``seconds`` in ``--json``: without the interpreter's start and imports), and the two
trees must give the same power figures for the same seed, or the comparison is refused.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLUGIN_DIRS = ("examples/force_matching", "examples/loadcell_board")


@dataclass(frozen=True)
class Paired:
    """Study seconds of each round, old and new; the rows both gave."""

    old_s: list[float]
    new_s: list[float]
    rows: list[dict]

    @property
    def ratio(self) -> float:
        """Old time over new time, the median of the rounds' ratios (> 1: the new is faster)."""
        return statistics.median(o / n for o, n in zip(self.old_s, self.new_s, strict=True))


def _export(rev: str, into: Path) -> Path:
    """``rev``'s tree, written out under ``into``."""
    into.mkdir(parents=True)
    archive = into / "tree.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(archive), rev], check=True)
    tree = into / "tree"
    with tarfile.open(archive) as tar:
        tar.extractall(tree, filter="data")
    return tree


def _power(tree: Path, protocol: str, studies: int, participants: int, seed: int) -> dict:
    """One ``study power`` run under ``tree``'s code, serial (one worker): its JSON."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(tree), *(str(tree / d) for d in PLUGIN_DIRS)]))
    proc = subprocess.run([sys.executable, "-m", "orchestrator", "study", "power", protocol,
                           "--participants", str(participants), "--studies", str(studies),
                           "--seed", str(seed), "-j", "1", "--json", "--quiet"],
                          cwd=tree, env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"study power under {tree} failed: {proc.stderr.strip()[-400:]}")
    return json.loads(proc.stdout)


def paired(rev: str, *, new: str | None = None, protocol: str = "protocols/user_study.yaml",
           studies: int = 3, participants: int = 15, seed: int = 1, rounds: int = 3) -> Paired:
    """``rounds`` interleaved pairs of ``rev``'s ``study power`` and this checkout's (or, with
    ``new``, that revision's: the checkout may then change while the bench runs)."""
    old_s: list[float] = []
    new_s: list[float] = []
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="paired-") as tmp:
        old_tree = _export(rev, Path(tmp) / "old")
        new_tree = ROOT if new is None else _export(new, Path(tmp) / "new")
        for i in range(rounds):
            order = [(old_tree, old_s), (new_tree, new_s)]
            for tree, times in order if i % 2 == 0 else order[::-1]:  # neither always first
                out = _power(tree, protocol, studies, participants, seed)
                times.append(float(out["seconds"]))
                if rows and out["rows"] != rows:
                    raise RuntimeError(f"{rev} and this checkout give different power figures "
                                       f"for seed {seed}: the change is not exact")
                rows = out["rows"]
    return Paired(old_s, new_s, rows)


def describe(rev: str, result: Paired, studies: int, participants: int,
             new: str | None = None) -> str:
    """One line: each side's median study time and the paired ratio."""
    old, mine = statistics.median(result.old_s), statistics.median(result.new_s)
    return (f"paired ({len(result.old_s)} rounds of study power, {studies} x {participants}, "
            f"one worker): {rev} {old:.2f} s, {new or 'this checkout'} {mine:.2f} s; old/new "
            f"x{result.ratio:.2f} (same power figures); rounds old/new: "
            + ", ".join(f"{o:.2f}/{n:.2f}" for o, n in zip(result.old_s, result.new_s,
                                                          strict=True)))
