"""The YAML layer of validation: compose with node marks (so every problem has file:line:col),
duplicate keys (PyYAML silently keeps the last), alias cycles, bad characters, and YAML data
turned into JSON-like data for the schema."""

from __future__ import annotations

from typing import Any

import yaml

from orchestrator.spec.problems import Problem

Path_ = tuple[str | int, ...]


def label(path: Path_) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "the document"


def show(x: Any) -> str:
    """A value as the operator would recognise it, with its kind."""
    kinds = {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
             list: "a list", dict: "a mapping", type(None): "empty"}
    kind = kinds.get(type(x), f"a {type(x).__name__}")
    if isinstance(x, list | dict):
        return kind
    if x is None:
        return "empty (null)"
    text = repr(x)
    return f"{kind} ({text[:40]}{'...' if len(text) > 40 else ''})"


def key_of(node: yaml.Node) -> str | None:
    """The normalised (stringified) key a key node constructs to; None if not a scalar."""
    if not isinstance(node, yaml.ScalarNode):
        return None
    try:
        # a throwaway constructor: SafeConstructor caches every node it builds
        return str(yaml.constructor.SafeConstructor().construct_object(node))
    except Exception:  # e.g. an int beyond Python's digit limit; the constructor reports it
        return node.value


class Doc:
    """The composed node tree of one file, and 1-based positions for data paths."""

    def __init__(self, filename: str, root: yaml.Node) -> None:
        self.filename = filename
        self.root = root

    def locate(self, path: Path_, *, key: bool = False) -> tuple[int, int]:
        """Line and column of the value at ``path`` (of its key with ``key=True``); the
        deepest existing ancestor when the path does not exist."""
        node: yaml.Node = self.root
        key_node: yaml.Node | None = None
        for part in path:
            nxt = None
            if isinstance(node, yaml.MappingNode):
                for k, v in node.value:
                    if key_of(k) == str(part):
                        nxt = (k, v)  # PyYAML keeps the last of duplicates; so do we
            elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
                if 0 <= part < len(node.value):
                    nxt = (None, node.value[part])
            if nxt is None:
                break
            key_node, node = nxt
        mark = (key_node if key and key_node is not None else node).start_mark
        return mark.line + 1, mark.column + 1

    def problem(self, path: Path_, message: str, *, key: bool = False) -> Problem:
        line, col = self.locate(path, key=key)
        return Problem(self.filename, line, col, message)


def structure_problems(doc: Doc) -> tuple[list[Problem], bool]:
    """Duplicate keys, alias cycles and non-scalar keys, each node visited once; the flag says
    whether the tree cannot be constructed (a cycle or a non-scalar key)."""
    problems: list[Problem] = []
    fatal = False
    done: set[int] = set()
    on_path: set[int] = set()

    def at(node: yaml.Node, msg: str, is_fatal: bool = False) -> None:
        nonlocal fatal
        fatal = fatal or is_fatal
        m = node.start_mark
        problems.append(Problem(doc.filename, m.line + 1, m.column + 1, msg))

    def walk(node: yaml.Node, path: Path_) -> None:
        if id(node) in on_path:
            at(node, f"{label(path)} refers to itself through an alias; allowed: "
                     "aliases of values that do not contain themselves", True)
            return
        if id(node) in done or isinstance(node, yaml.ScalarNode):
            return
        on_path.add(id(node))
        if isinstance(node, yaml.MappingNode):
            seen: dict[str, yaml.Node] = {}
            for k, v in node.value:
                name = key_of(k)
                if name is None:
                    at(k, f"a key in {label(path)} is a {k.id}; allowed: plain names as keys",
                       True)
                    walk(v, path)
                    continue
                if name in seen and name != "<<":
                    first = seen[name].start_mark.line + 1
                    at(k, f"duplicate key '{name}' in {label(path)} (first on line {first}); "
                          "allowed: each key once")
                seen.setdefault(name, k)
                walk(v, (*path, name))
        else:
            for i, child in enumerate(node.value):
                walk(child, (*path, i))
        on_path.discard(id(node))
        done.add(id(node))

    walk(doc.root, ())
    return problems, fatal


def _tab_at(text: str, index: int) -> tuple[int, int] | None:
    """Line and column of the tab at ``index``, or of the last tab before it on that line or
    the line before (where PyYAML's mark can lag behind the tab that stopped it)."""
    start = text.rfind("\n", 0, max(text.rfind("\n", 0, index), 0)) + 1
    pos = index if text[index:index + 1] == "\t" else text.rfind("\t", start, index)
    if pos < 0:
        return None
    return text.count("\n", 0, pos) + 1, pos - (text.rfind("\n", 0, pos) + 1) + 1


def yaml_problem(filename: str, exc: yaml.MarkedYAMLError, text: str = "") -> Problem:
    mark = exc.problem_mark or exc.context_mark
    line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
    what = exc.problem or "malformed YAML"
    about_tab = "'\\t'" in what or "\t" in what or "tab" in what
    tab = _tab_at(text, mark.index) if mark and "\t" in text else None
    if tab is not None and not about_tab and mark is not None:
        # another error, caused by a tab in the indentation of this line or the one before
        lines = text.splitlines()[max(mark.line - 1, 0):mark.line + 1]
        about_tab = any("\t" in ln[:len(ln) - len(ln.lstrip(" \t"))] for ln in lines)
    if tab is not None and about_tab:
        line, col = tab
        return Problem(filename, line, col, "a tab character here: YAML indents with spaces "
                       "and a tab may not stand before a value; allowed: spaces, never tabs")
    if "'\\t'" in what or "\t" in what:
        allowed = "indent with spaces, never tabs"
    elif isinstance(exc, yaml.constructor.ConstructorError):
        allowed = "plain YAML values (no tags such as !!python/...)"
    elif isinstance(exc, yaml.composer.ComposerError):
        allowed = "one YAML document per file, aliases defined before use"
    else:
        allowed = "well-formed YAML (mind indentation, colons, quotes and brackets)"
    context = f" ({exc.context})" if exc.context else ""
    return Problem(filename, line, col, f"YAML syntax: {what}{context}; allowed: {allowed}")


def reader_problem(filename: str, text: str, exc: yaml.reader.ReaderError) -> Problem:
    """A character YAML does not allow (control characters, ...), at its position."""
    pos = min(max(exc.position, 0), len(text))
    line = text.count("\n", 0, pos) + 1
    col = pos - (text.rfind("\n", 0, pos) + 1) + 1
    return Problem(filename, line, col, f"the character {exc.character!r} is not allowed in "
                   "YAML; allowed: printable text (tabs only inside quoted values)")


def normalise(x: Any, path: Path_, doc: Doc, problems: list[Problem],
               memo: dict[int, Any] | None = None) -> Any:
    """YAML data -> JSON-like data: keys become strings, tuples lists (sets and dates stay,
    so the schema reports their type). Shared (aliased) values are converted once, so an
    alias bomb costs its size on disk, not its expanded size."""
    memo = {} if memo is None else memo
    if isinstance(x, dict | list | tuple) and id(x) in memo:
        return memo[id(x)]
    if isinstance(x, dict):
        out: dict[str, Any] = {}
        memo[id(x)] = out
        for k, v in x.items():
            name = str(k)
            if name in out:
                problems.append(doc.problem((*path, name), f"key '{name}' in {label(path)} is "
                                            "written twice in different forms; allowed: each "
                                            "key once", key=True))
            out[name] = normalise(v, (*path, name), doc, problems, memo)
        return out
    if isinstance(x, list | tuple):
        items: list[Any] = []
        memo[id(x)] = items
        items.extend(normalise(v, (*path, i), doc, problems, memo) for i, v in enumerate(x))
        return items
    return x

