"""docs/architecture.md maps every room: each package and loose module of ``orchestrator/`` and
``hardware/`` is in the tree of "The rooms", and every module has its row under "Every module,
one line each", so a new module cannot arrive without its line, nor a moved one leave a stale
row behind."""

from __future__ import annotations

import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MAP = ROOT / "docs" / "architecture.md"
PACKAGES = ("orchestrator", "hardware")
ROW_PATH = re.compile(r"^\|\s*`((?:orchestrator|hardware)/[\w/]*?(?:\.py|/))`\s*\|")


def modules() -> list[str]:
    """Every Python file under the packages, from the root: a package's ``__init__.py``
    stands for the package's folder (``orchestrator/api/``)."""
    found = []
    for top in PACKAGES:
        for folder, dirs, files in os.walk(ROOT / top):  # symlinks (shipped data) not followed
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            rel = Path(folder).relative_to(ROOT).as_posix()
            for name in sorted(files):
                if not name.endswith(".py"):
                    continue
                if name == "__init__.py" and rel not in PACKAGES:
                    found.append(f"{rel}/")
                else:
                    found.append(f"{rel}/{name}")
    return found


def section(text: str, title: str) -> str:
    start = text.index(f"## {title}")
    nxt = text.find("\n## ", start + 1)
    return text[start:] if nxt < 0 else text[start:nxt]


def rows(text: str) -> list[str]:
    """The module paths of the "Every module" tables (HTML comments are placeholders)."""
    body = re.sub(r"<!--.*?-->", "", section(text, "Every module, one line each"), flags=re.S)
    return [m.group(1) for line in body.splitlines() if (m := ROW_PATH.match(line))]


def rooms(text: str) -> dict[str, set[str]]:
    """The names each top folder's entries give in the tree of "The rooms"."""
    block = section(text, "The rooms").split("```")[1]
    names: dict[str, set[str]] = {}
    current = None
    for line in block.splitlines():
        if line[:1] not in ("", " "):
            current = line.split()[0].rstrip("/")
            names[current] = set()
        elif current and line.startswith("  ") and line[2:3] != " ":
            field = re.split(r"\s{2,}", line[2:], maxsplit=1)[0]  # names, 2 spaces, words
            if field.startswith("#"):  # a group's heading, not a room
                continue
            names[current] |= {n.strip() for n in field.split(",") if n.strip()}
    return names


def test_every_module_under_orchestrator_and_hardware_has_its_row_in_the_map() -> None:
    named = set(rows(MAP.read_text()))
    missing = [m for m in modules() if m not in named]
    assert missing == [], ("docs/architecture.md, \"Every module, one line each\": add a row "
                           "`| `path` | what it does |` for:\n" + "\n".join(missing))


def test_every_row_of_the_map_names_a_module_that_exists() -> None:
    stale = [r for r in rows(MAP.read_text()) if r not in set(modules())]
    assert stale == [], "docs/architecture.md names modules that are gone:\n" + "\n".join(stale)


def test_every_package_and_loose_module_is_a_room_in_the_tree() -> None:
    tree = rooms(MAP.read_text())
    missing = []
    for top in PACKAGES:
        for entry in sorted((ROOT / top).iterdir()):
            if entry.name.startswith(("_", ".")) and entry.name != "__main__.py":
                continue
            if entry.is_dir() and (entry / "__init__.py").is_file():
                want = f"{entry.name}/"
            elif entry.suffix == ".py":
                want = entry.stem
            else:
                continue
            if want not in tree.get(top, set()):
                missing.append(f"{top}/{entry.name}")
    assert missing == [], ("docs/architecture.md, \"The rooms\": name these in the tree's "
                           "first column:\n" + "\n".join(missing))


def test_the_map_check_reads_rows_and_the_tree_as_written() -> None:
    text = ("## The rooms\n\n```\norchestrator/   pkg\n  # the run\n  a, b/        what\n"
            "                 more a/ words\n```\n\n## Every module, one line each\n\n"
            "| `orchestrator/a.py` | x |\n<!-- | `orchestrator/c.py` | later | -->\n"
            "| see `orchestrator/d.py` | not a row |\n")
    assert rows(text) == ["orchestrator/a.py"]
    assert rooms(text)["orchestrator"] == {"a", "b/"}
