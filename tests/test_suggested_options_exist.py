"""Every option an analysis message suggests is one the command accepts: the strings of the
modules whose messages `analyze` and `study analyze` print are scanned for ``--option``, and
each is looked up in that command's own parser (a message once suggested --protocol NAME and
--allow-mixed-protocols to `study analyze`, which took neither)."""

from __future__ import annotations

import argparse
import ast
import re
from pathlib import Path

import pytest

from orchestrator.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")
ANALYSIS = sorted((ROOT / "orchestrator" / "analysis").glob("*.py"))
# the original-rig reader's messages only arise from a tree of original-rig files, which
# study analyze never reads (its sessions are the study's own)
RIG_ONLY = {"legacy.py"}
SOURCES = {
    ("analyze",): [ROOT / "orchestrator" / "commands" / "analyze.py", *ANALYSIS],
    ("study", "analyze"): [ROOT / "orchestrator" / "study" / "report.py",
                           *(p for p in ANALYSIS if p.name not in RIG_ONLY)],
}


def _docstrings(tree: ast.AST) -> set[int]:
    """ids of the docstring nodes: they describe code for developers, not messages."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value,
                                                                     ast.Constant):
                out.add(id(body[0].value))
    return out


def suggested_options(path: Path) -> dict[str, int]:
    """``--option`` -> the first line it appears on, in the string literals of ``path``
    (f-strings' literal parts included), docstrings left out."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = _docstrings(tree)
    found: dict[str, int] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            for opt in OPTION.findall(node.value):
                found.setdefault(opt, node.lineno)
    return found


def _parser(words: tuple[str, ...]) -> argparse.ArgumentParser:
    parser = build_parser()
    for word in words:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = sub.choices[word]
    return parser


@pytest.mark.parametrize("command", list(SOURCES), ids=" ".join)
def test_every_option_a_message_suggests_is_accepted_by_the_command(command):
    accepted = set(_parser(command)._option_string_actions)
    missing = [f"{path.relative_to(ROOT)}:{line}: {opt}"
               for path in SOURCES[command] for opt, line in suggested_options(path).items()
               if opt not in accepted]
    assert not missing, f"handshake {' '.join(command)} does not accept: {missing}"


def test_every_option_the_other_study_steps_suggest_is_accepted_by_one_of_them():
    # init, next, dry-run, status, withdraw: a message may send the user from one step to
    # another (`study next` after `study init`), so the option must exist in some step
    study = _parser(("study",))
    sub = next(a for a in study._actions if isinstance(a, argparse._SubParsersAction))
    accepted = {o for p in sub.choices.values() for o in p._option_string_actions}
    sources = [ROOT / "orchestrator" / "commands" / "study.py",
               *(p for p in sorted((ROOT / "orchestrator" / "study").glob("*.py"))
                 if p.name != "report.py")]
    missing = [f"{path.relative_to(ROOT)}:{line}: {opt}" for path in sources
               for opt, line in suggested_options(path).items() if opt not in accepted]
    assert not missing, f"no study step accepts: {missing}"


def test_the_scan_finds_the_options_the_version_choice_suggests():
    # the scan itself: the messages that choose a protocol version are seen
    found = suggested_options(ROOT / "orchestrator" / "analysis" / "selection.py")
    assert {"--protocol", "--protocol-sha", "--allow-mixed-protocols",
            "--include-aborted"} <= set(found)
