"""A trial's kind comes from its session's frozen schedule, not from the phase's name in the
file name: a phase may be named anything (two phases of one kind must be), and a kind's
analysis role and its report section must still find its trials."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.analysis import dataset, readers
from orchestrator.scripting import dry_run

PROTOCOL = """\
name: named_phases
phases:
  - {kind: calibrate_q0, mode: hand_size, hand_size: 3}
  - {kind: step, name: warmup, levels: [8000, 9000], hold_s: 1.0, repeats: 1, rest_s: 0.2}
  - {kind: pseudorandom, name: step_like, hold_s: 1.0, repeats: 1, rest_s: 0.2, count: 3,
     seed: 44}
"""


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("named")
    protocol = root / "named_phases.yaml"
    protocol.write_text(PROTOCOL)
    run = dry_run(protocol, "N01", sessions=root / "sessions", seed=1)
    assert run.completed, run.reason
    return run.session


def test_each_trial_gets_its_kind_from_the_schedule_whatever_the_phase_is_called(session):
    s = dataset.Session(session, readers.read_manifest(session / "manifest.json"), [])
    kinds = {p.name: dataset.session_trial(p, s).kind for p in sorted(session.glob("0*.csv"))}
    assert kinds == {"01-calibrate_q0.csv": "calibrate_q0", "02-warmup.csv": "step",
                     "03-step_like.csv": "pseudorandom"}


def test_the_schedule_is_read_from_the_manifests_trials_and_from_an_older_bare_list():
    trials = [{"index": 1, "phase": "warmup", "kind": "step"}]
    assert readers.schedule_trials({"schedule": {"trials": trials}}) == trials
    assert readers.schedule_trials({"schedule": trials}) == trials
    assert readers.schedule_trials({}) == []
