"""One YAML file read for validation: bytes -> text (a non-UTF-8 byte is a problem at its
position), then YAML -> node tree and data, every problem at ``file:line:col``. The protocol
loader and the rig-profile loader both read through here; each adds its own schema and checks."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from orchestrator.spec.problems import Problem
from orchestrator.spec.yamldoc import (
    Doc,
    normalise,
    reader_problem,
    structure_problems,
    yaml_problem,
)

Checks = Callable[[Doc, Any], list[Problem]]


def read_text(path: Path, allowed: str) -> tuple[str, bytes]:
    """The file's text and bytes; raises ValueError holding one Problem when it cannot be read
    or is not UTF-8 (``allowed`` ends the 'cannot read' message)."""
    name = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise UnreadableFile(Problem(name, 1, 1, f"cannot read the file ({exc.strerror}); "
                                     f"allowed: {allowed}")) from None
    try:
        return raw.decode("utf-8"), raw
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        col = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise UnreadableFile(Problem(name, line, col, "the file is not UTF-8 text; allowed: "
                                     "UTF-8")) from None


class UnreadableFile(ValueError):
    """A file that could not be read as text; ``problem`` says where and why."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        super().__init__(str(problem))


def analyse(text: str, filename: str, checks: Checks, empty: str
            ) -> tuple[list[Problem], dict[str, Any] | None, Doc | None]:
    """Every problem in ``text`` (YAML, then ``checks`` of the data), the normalised data when
    there are none, and the node tree for positions. ``empty`` says what an empty file lacks."""
    try:
        loader = yaml.SafeLoader(text)
    except yaml.reader.ReaderError as exc:
        return [reader_problem(filename, text, exc)], None, None
    try:
        try:
            root = loader.get_single_node()
        except yaml.MarkedYAMLError as exc:
            return [yaml_problem(filename, exc, text)], None, None
        except yaml.reader.ReaderError as exc:
            return [reader_problem(filename, text, exc)], None, None
        except RecursionError:
            return [Problem(filename, 1, 1, "YAML nested too deeply; allowed: the shallow "
                            "structure of `handshake schema`")], None, None
        if root is None:
            return [Problem(filename, 1, 1, f"the file is empty; allowed: {empty}")], None, None
        doc = Doc(filename, root)
        problems, fatal = structure_problems(doc)
        if fatal:
            return problems, None, doc  # construction would recurse forever or fail on keys
        try:
            raw = loader.construct_document(root)
        except yaml.MarkedYAMLError as exc:
            return [*problems, yaml_problem(filename, exc, text)], None, doc
        except (ValueError, TypeError, RecursionError, OverflowError) as exc:
            m = root.start_mark
            return [*problems, Problem(filename, m.line + 1, m.column + 1,
                                       f"cannot read a value: {str(exc)[:120]}; allowed: plain "
                                       "numbers, text, lists and mappings")], None, doc
    finally:
        loader.dispose()
    data = normalise(raw, (), doc, problems)
    problems.extend(checks(doc, data))
    problems = sorted(set(problems), key=lambda p: (p.line, p.col, p.message))
    return problems, (data if not problems else None), doc
