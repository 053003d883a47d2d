"""The public API (orchestrator.api) is the whole surface a plug-in needs: its names exist, its
signatures are typed without ``Any``, the built-in kinds and the example import nothing else
of the program (beside the standard library and numpy), and converting the built-in kinds to
declared parameters left their JSON Schema as it was."""

from __future__ import annotations

import ast
import inspect
import json
import re
import sys
from pathlib import Path

import orchestrator.api as api
from orchestrator.protocol import json_schema
from orchestrator.protocol.registry import BUILTIN_PHASE_MODULES, build_registry

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "force_matching" / "handshake_force_matching"
ANY = re.compile(r"\bAny\b")


def test_every_name_in_all_exists_and_the_version_is_major_dot_minor() -> None:
    missing = [n for n in api.__all__ if not hasattr(api, n)]
    assert missing == []
    assert len(api.__all__) == len(set(api.__all__))
    assert re.fullmatch(r"\d+\.\d+", api.API_VERSION)


def _annotations(obj: object) -> list[str]:
    """Every annotation of a function's signature, or of a class's attributes and methods."""
    out: list[str] = []
    if inspect.isclass(obj):
        for klass in obj.__mro__:
            if not klass.__module__.startswith("orchestrator"):
                continue
            out += [str(a) for a in getattr(klass, "__annotations__", {}).values()]
            for member in vars(klass).values():
                fn = member.fget if isinstance(member, property) else member
                fn = getattr(fn, "__func__", fn)
                if inspect.isfunction(fn):
                    out += [str(a) for a in fn.__annotations__.values()]
    elif inspect.isfunction(obj):
        out += [str(a) for a in obj.__annotations__.values()]
    return out


def test_no_signature_of_the_api_is_typed_any() -> None:
    offenders = {n: [a for a in _annotations(getattr(api, n)) if ANY.search(a)]
                 for n in api.__all__}
    assert {n: a for n, a in offenders.items() if a} == {}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out |= ({f"{node.module}.{a.name}" for a in node.names}
                    if node.module == "orchestrator" else {node.module})
    return out


def _allowed(module: str, own: str) -> bool:
    top = module.split(".")[0]
    return (module == "orchestrator.api" or module.startswith("orchestrator.api.")
            or top in sys.stdlib_module_names or top in ("__future__", "numpy", own))


def test_the_built_in_kinds_and_the_example_import_only_the_api_stdlib_and_numpy() -> None:
    kinds = [ROOT / (m.replace(".", "/") + ".py") for m in BUILTIN_PHASE_MODULES]
    files = {p: "orchestrator.phases" for p in kinds}
    files |= {p: "handshake_force_matching" for p in EXAMPLE.glob("*.py")}
    bad = {str(p.relative_to(ROOT)): sorted(m for m in _imports(p) if not _allowed(m, own))
           for p, own in files.items()}
    assert {p: m for p, m in bad.items() if m} == {}
    assert len(files) >= 9


def _strip(x: object) -> object:
    if isinstance(x, dict):
        return {k: _strip(v) for k, v in x.items() if k != "description"}
    if isinstance(x, list):
        return [_strip(v) for v in x]
    return x


def test_the_built_in_kinds_schemas_are_what_they_were_before_declared_parameters() -> None:
    before = json.loads((ROOT / "tests" / "data" / "kind_schemas.json").read_text())
    now = json_schema(build_registry(entry_points=False))["$defs"]
    assert {k: _strip(now[k]) for k in before} == before


def test_the_example_phase_fits_on_120_lines() -> None:
    assert len((EXAMPLE / "phase.py").read_text().splitlines()) <= 120
