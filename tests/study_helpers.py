"""A small study for the study tests: auto q0 and three controllers, one repetition, short
trials, so a participant's dry run takes about a second of CPU."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from orchestrator.cli import main as handshake

MINI = """\
name: mini_study
hardware:
  hand: {url: "qbsim://rig"}
  sensors: {url: "fsrsim://rig", rate_hz: 100}
phases:
  - {kind: calibrate_q0, mode: auto, auto_speed_ticks_per_s: 6000}
  - kind: user_study
    controllers: [C1, C2, C3]
    repetitions: 1
    order: blocks
    seed: 7
    max_trial_s: 6
"""


def make_study(tmp: Path, n: int = 3, *extra: str, name: str = "study") -> tuple[Path, Path]:
    """(the study folder, its protocol file), created with ``handshake study init``."""
    protocol = tmp / "mini_study.yaml"
    if not protocol.exists():
        protocol.write_text(MINI)
    folder = tmp / name
    code = handshake(["study", "init", str(folder), "--protocol", str(protocol),
                      "--participants", str(n), *extra])
    assert code == 0
    return folder, protocol


def status(folder: Path, capsys) -> dict:
    """``study status --json`` as a dict (clears what was printed before)."""
    capsys.readouterr()
    assert handshake(["study", "status", str(folder), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def journal(folder: Path) -> list[dict]:
    """The study journal's events, in order."""
    return [json.loads(x) for x in (folder / "journal.jsonl").read_text().splitlines()]


def trial_digests(folder: Path) -> dict[str, dict[str, str]]:
    """participant -> trial file name -> SHA-256, over every session of the study."""
    out: dict[str, dict[str, str]] = {}
    for f in sorted((folder / "sessions").glob("*/*/[0-9]*.csv")):
        out.setdefault(f.parent.parent.name, {})[f.name] = hashlib.sha256(
            f.read_bytes()).hexdigest()
    return out


def tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` and its bytes (to prove that nothing was written)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}
