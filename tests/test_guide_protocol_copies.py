"""Following the guide never breaks the tests: a copy saved beside the shipped protocols, and
a draft with a tab in protocols/local/, leave the shipped-protocol tests passing."""

from __future__ import annotations

import re
import subprocess
import sys

from tests.plugin_dists import ROOT


def test_a_saved_copy_and_a_broken_draft_do_not_break_the_shipped_protocol_tests() -> None:
    copy = ROOT / "protocols" / "my_study_guide_test.yaml"
    draft = ROOT / "protocols" / "local" / "draft_guide_test.yaml"
    copy.write_text((ROOT / "protocols" / "user_study.yaml").read_text())
    draft.write_text("name: draft\nphases:\n\t- kind: step\n")  # a tab: not valid YAML
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
             "tests/test_protocol_shipped.py", "tests/test_machine_structure.py"],
            cwd=ROOT, capture_output=True, text=True, timeout=300, check=False)
    finally:
        copy.unlink()
        draft.unlink()
    assert proc.returncode == 0, proc.stdout[-2000:]
    assert (ROOT / ".gitignore").read_text().count("protocols/local/*") == 1


def test_every_protocol_the_guide_runs_is_shipped_or_the_copy_it_told_you_to_make() -> None:
    text = (ROOT / "docs" / "user-guide.md").read_text()
    named = re.findall(r"handshake [a-z-]+ ([\w./-]+\.yaml)", text)
    astray = [p for p in named
              if not (ROOT / p).is_file() and not p.startswith("protocols/local/")]
    assert named and astray == [], f"the guide saves copies in protocols/local/: {astray}"
