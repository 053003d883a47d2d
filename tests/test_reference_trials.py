"""The shipped protocols write byte-identical trial files for the same participant and seed."""

from __future__ import annotations

import json

from tests.reference_trials import REFERENCE, digests


def test_shipped_protocols_write_the_reference_trial_files_byte_for_byte(tmp_path):
    want = json.loads(REFERENCE.read_text())["protocols"]
    found = digests(tmp_path / "sessions")
    assert set(found) == set(want)
    for protocol, files in want.items():
        assert sorted(found[protocol]) == sorted(files), protocol
        changed = [f for f in files if found[protocol][f] != files[f]]
        assert not changed, f"{protocol}: {changed} differ from tests/data/reference_trials.json"
