"""Extending is adding, not editing: no module of the core names a phase kind. A kind's name
may appear in a string only in its own module (orchestrator/phases/<kind>.py) and in the
registry's list of built-in modules; other code asks the registry (a kind's analysis role,
thesis section, questionnaire, q0).

The checker reads every string constant but docstrings, f-strings' constant parts included. A
string that is a kind's name is refused wherever it stands (a dict key, a subscript, an
argument); a kind's name inside a string without whitespace (a glob, a file name, a piece of
one) is refused too, and so is importing a kind's module (its KIND_NAME is its name by
another route). Prose (a message, a help text: a string with whitespace) may mention a kind.
The only exemptions are the data fields listed in FIELDS, as a key or subscript in the modules
listed.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

from orchestrator.protocol.registry import build_registry

ROOT = Path(__file__).resolve().parent.parent
ALLOWED = {"orchestrator/protocol/registry.py"}
# data fields that merely share a kind's name: the thesis calls each level of a hold sequence
# a step, and the step-means rows number them under "step" (orchestrator/analysis/transient.py;
# columns.py declares those tables' columns)
FIELDS = {"step": {"orchestrator/analysis/transient.py", "orchestrator/analysis/report.py",
                   "orchestrator/analysis/plots.py", "orchestrator/analysis/columns.py"}}


def _docstrings(tree: ast.AST) -> set[int]:
    return {id(node.body[0].value) for node in ast.walk(tree)
            if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef
                          | ast.AsyncFunctionDef)
            and node.body and isinstance(node.body[0], ast.Expr)}


def _keys(tree: ast.AST) -> set[int]:
    """The string constants that stand as a dict display's key or a subscript."""
    keys = {id(k) for n in ast.walk(tree) if isinstance(n, ast.Dict) for k in n.keys if k}
    # a table's declared column names (analysis/columns.py) are the same fields, listed
    columns = {id(e) for n in ast.walk(tree) if isinstance(n, ast.Dict) for v in n.values
               if isinstance(v, ast.List) for e in v.elts}
    return keys | columns | {id(n.slice) for n in ast.walk(tree)
                             if isinstance(n, ast.Subscript)}


def kind_names_in(source: str, rel: str, kinds: set[str]) -> list[tuple[int, str]]:
    """(line, kind) for every kind named in ``source`` (the module ``rel``) against the rule."""
    tree = ast.parse(source)
    skip, keys = _docstrings(tree), _keys(tree)
    token = re.compile(r"(?<![A-Za-z0-9_])(" + "|".join(map(re.escape, sorted(kinds)))
                       + r")(?![A-Za-z0-9_])")
    found = []
    for n in ast.walk(tree):
        if isinstance(n, ast.ImportFrom) and n.module:
            package, _, module = n.module.rpartition(".")
            if package == "orchestrator.phases" and module in kinds:
                found.append((n.lineno, module))
        if not (isinstance(n, ast.Constant) and isinstance(n.value, str)) or id(n) in skip:
            continue
        if n.value in kinds:
            if not (id(n) in keys and rel in FIELDS.get(n.value, ())):
                found.append((n.lineno, n.value))
        elif not any(c.isspace() for c in n.value):
            found += [(n.lineno, m.group(1)) for m in token.finditer(n.value)]
    return found


def test_no_phase_kind_is_named_outside_its_own_module() -> None:
    kinds = set(build_registry(entry_points=False).phases)
    found = []
    for folder in ("orchestrator", "hardware"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel in ALLOWED:
                continue
            own = path.stem if path.parent.name == "phases" else None
            for line, kind in kind_names_in(path.read_text(encoding="utf-8"), rel, kinds):
                if kind != own:
                    found.append(f"{rel}:{line}: {kind!r}")
    assert not found, "phase kinds named outside their module:\n" + "\n".join(found)


KINDS = {"user_study", "pseudorandom", "fsr_calibration", "step"}
SAMPLE = '''"""A docstring may say user_study."""
phase = registry().phases["user_study"]
weights = {"pseudorandom": 1}
files = sorted(folder.rglob("*-fsr_calibration*.csv"))
name = f"{index:02d}-pseudorandom-{controller}.csv"
print("run the user_study phase first")  # prose may mention a kind
table = f"step_means_{kind}"  # a kind's name inside a longer word is not that name
from orchestrator.phases.user_study import KIND_NAME
'''
FIELD = '''row = {"step": 1}
level = row["step"]
trial = make("step")
'''


def test_the_checker_refuses_a_kind_as_subscript_dict_key_glob_f_string_and_import() -> None:
    found = sorted(kind_names_in(SAMPLE, "orchestrator/sample.py", KINDS))
    assert found == [(2, "user_study"), (3, "pseudorandom"), (4, "fsr_calibration"),
                     (5, "pseudorandom"), (8, "user_study")]


def test_a_listed_data_field_passes_only_as_a_key_and_only_in_the_modules_listed() -> None:
    assert sorted(kind_names_in(FIELD, "orchestrator/analysis/transient.py", KINDS)) == [
        (3, "step")]
    assert sorted(kind_names_in(FIELD, "orchestrator/sample.py", KINDS)) == [
        (1, "step"), (2, "step"), (3, "step")]
