"""The dependency arrow points one way: hardware never imports the orchestrator."""

import ast
from pathlib import Path

import hardware


def test_no_hardware_module_imports_the_orchestrator():
    root = Path(hardware.__file__).parent
    offenders = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            else:
                continue
            bad = [n for n in names if n.split(".")[0] == "orchestrator"]
            offenders += [f"{path}:{node.lineno} {n}" for n in bad]
    assert offenders == []
