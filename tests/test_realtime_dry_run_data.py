"""``--rt`` (and a protocol's ``realtime:`` section) change nothing in a dry run's trial files."""

from __future__ import annotations

import json
from pathlib import Path

from orchestrator.cli import main
from tests.realtime_drive import skip_without_fifo

ROOT = Path(__file__).resolve().parents[1]


def _trials(capsys, root: Path, *extra: str) -> dict[str, bytes]:
    code = main(["dry-run", str(ROOT / "protocols/step.yaml"), "--participant", "same01",
                 "--seed", "3", "--sessions", str(root), "--quiet", *extra])
    out = capsys.readouterr().out.strip().splitlines()
    assert code == 0
    session = Path(out[-1])
    return {p.name: p.read_bytes() for p in sorted(session.glob("[0-9]*.csv"))}, session


def test_rt_changes_no_byte_of_the_trial_files(tmp_path, capsys):
    skip_without_fifo()
    plain, _ = _trials(capsys, tmp_path / "plain")
    rt, session = _trials(capsys, tmp_path / "rt", "--rt", "80")
    assert plain and list(plain) == list(rt)
    for name in plain:
        assert plain[name] == rt[name], f"{name} differs under --rt"
    m = json.loads((session / "manifest.json").read_text())
    assert m["realtime"]["granted"]["threads"]["loop"]["policy"] == "SCHED_FIFO"
