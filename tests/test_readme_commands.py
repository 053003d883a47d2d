"""The README's command table names every command the CLI has, so a new one (``handshake
xdf`` was missing) is found from the front page."""

from __future__ import annotations

import argparse
from pathlib import Path

from orchestrator.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent


def test_the_readme_command_table_names_every_command() -> None:
    text = (ROOT / "README.md").read_text()
    start = text.index("| command | what it does |")
    table = text[start:text.index("\n\n", start)]
    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    assert len(sub.choices) > 10
    missing = [name for name in sub.choices if f"`handshake {name}" not in table]
    assert missing == []
