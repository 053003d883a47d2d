"""Extending is adding, not editing: no module of the core names a phase kind. A kind's name
may appear as a string only in its own module (orchestrator/phases/<kind>.py) and in the
registry's list of built-in modules; other code asks the registry (a kind's analysis role,
questionnaire, q0) or imports the kind module's own KIND_NAME."""

from __future__ import annotations

import ast
from pathlib import Path

from orchestrator.registry import build_registry

ROOT = Path(__file__).resolve().parent.parent
ALLOWED = {"orchestrator/registry.py"}


def _string_constants(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                  if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef)
                  and node.body and isinstance(node.body[0], ast.Expr)}
    # a key of a table row or of a summary ({"step": 3}, row["step"]) names a field of the
    # data — the thesis calls each level of a hold sequence a step — not an experiment kind
    fields = {id(k) for n in ast.walk(tree) if isinstance(n, ast.Dict) for k in n.keys if k}
    fields |= {id(n.slice) for n in ast.walk(tree) if isinstance(n, ast.Subscript)}
    docstrings |= fields
    return [(n.lineno, n.value) for n in ast.walk(tree)
            if isinstance(n, ast.Constant) and isinstance(n.value, str)
            and id(n) not in docstrings]


def test_no_phase_kind_name_is_a_string_literal_outside_its_own_module() -> None:
    kinds = set(build_registry(entry_points=False).phases)
    found = []
    for folder in ("orchestrator", "hardware"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel in ALLOWED:
                continue
            own = path.stem if path.parent.name == "phases" else None
            for line, text in _string_constants(path):
                if text in kinds and text != own:
                    found.append(f"{rel}:{line}: {text!r}")
    assert not found, "phase kinds named outside their module:\n" + "\n".join(found)
