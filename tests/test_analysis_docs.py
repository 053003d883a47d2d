"""Every analyze option is in --help and in the user guide with an example."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from orchestrator.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
NEW = ("--recipe", "--min-handshake-s", "--merge-gap-s", "--count", "--weight", "--duration",
       "--controller-map", "--keep-going", "--include-aborted", "--allow-mixed-protocols",
       "--protocol", "--protocol-sha", "--tw", "--compare")


def _help() -> str:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return sub.choices["analyze"].format_help()


@pytest.mark.parametrize("flag", NEW)
def test_every_analyze_option_has_help_and_a_user_guide_example(flag):
    assert re.search(rf"{re.escape(flag)}\b", _help())
    guide = (ROOT / "docs" / "user-guide.md").read_text()
    examples = [ln for ln in guide.splitlines()
                if ln.startswith("handshake analyze") and re.search(rf"{re.escape(flag)}\b", ln)]
    assert examples, f"no example of {flag} in docs/user-guide.md"
