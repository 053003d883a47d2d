"""Every ``path.py: Name`` the docs point at exists: a renamed function cannot leave
docs/model.md or docs/architecture.md pointing at nothing."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
REF = re.compile(r"`((?:orchestrator|hardware)/[\w/]+)\.py: ([A-Za-z_][\w.]*)`")
DOCS = sorted((ROOT / "docs").glob("*.md"))


def references() -> list[tuple[str, str, str]]:
    found = []
    for doc in DOCS:
        for m in REF.finditer(doc.read_text()):
            found.append((doc.name, m.group(1), m.group(2)))
    return found


def test_the_model_and_architecture_pages_name_code():
    names = {doc for doc, _, _ in references()}
    assert {"model.md", "architecture.md"} <= names


@pytest.mark.parametrize("doc,path,name", references(), ids=lambda v: str(v))
def test_a_named_function_exists(doc, path, name):
    assert (ROOT / f"{path}.py").is_file(), f"{doc}: {path}.py is not a file"
    obj = importlib.import_module(path.replace("/", "."))
    for part in name.split("."):
        assert hasattr(obj, part), f"{doc}: {path}.py has no {name}"
        obj = getattr(obj, part)
