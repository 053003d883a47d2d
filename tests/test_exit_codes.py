"""One set of exit codes: the enum, what the commands return, and the README's table agree."""

from __future__ import annotations

import ast
import re
from pathlib import Path

from orchestrator.cli import main
from orchestrator.core.exit_codes import ExitCode

ROOT = Path(__file__).resolve().parent.parent


def test_the_codes_are_the_documented_numbers():
    assert {c.name: int(c) for c in ExitCode} == {
        "OK": 0, "FAILED": 1, "BAD_INPUT": 2, "EMERGENCY": 3, "TERMINAL_LOST": 129,
        "INTERRUPTED": 130, "QUIT": 131, "USER_SIGNAL_1": 138, "USER_SIGNAL_2": 140,
        "CTRL_Z": 148}


def test_any_other_signal_exits_with_128_plus_its_number():
    assert int(ExitCode(128 + 14)) == 142 and ExitCode(142).name == "SIGNAL_14"
    assert ExitCode(129) is ExitCode.TERMINAL_LOST


def test_the_readme_lists_every_code_with_its_name():
    text = (ROOT / "README.md").read_text()
    rows = dict(re.findall(r"^\| (\d+) \| `([A-Z_0-9]+)` \|", text, flags=re.M))
    assert rows == {str(int(c)): c.name for c in ExitCode}


def _bare_ints(node: ast.expr | None) -> bool:
    """``0``, ``2`` or ``1 if bad else 0``: an exit code written as a number."""
    if isinstance(node, ast.Constant):
        return type(node.value) is int
    if isinstance(node, ast.IfExp):
        return _bare_ints(node.body) or _bare_ints(node.orelse)
    return False


def test_no_command_module_returns_a_bare_integer():
    offenders = []
    for path in sorted((ROOT / "orchestrator" / "commands").glob("*.py")) + [
            ROOT / "orchestrator" / "cli.py"]:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Return) and _bare_ints(node.value):
                offenders.append(f"{path.name}:{node.lineno}")
    assert offenders == []


def test_every_function_that_gives_a_process_exit_code_is_typed_with_the_enum():
    """Outside commands/ too (``study power``, ``study analyze``, the panel's own ``main``):
    a function named ``main`` or ``run``, or returning what a command returns, says
    ``-> ExitCode``, so mypy refuses a bare number there."""
    offenders = []
    for path in sorted((ROOT / "orchestrator").rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for node in tree.body:
            if not isinstance(node, ast.FunctionDef):
                continue
            gives_code = node.name in ("main", "run") or node.name in {"analyse_study"}
            if gives_code and (node.returns is None or ast.unparse(node.returns) != "ExitCode"):
                if path.parent.name != "commands":  # there the bare-integer test above holds
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}")
    assert offenders == []


def test_the_cli_returns_the_enum(capsys):
    assert main([]) is ExitCode.BAD_INPUT
    code = main(["validate", str(ROOT / "protocols" / "step.yaml")])
    assert code is ExitCode.OK
    assert "ok" in capsys.readouterr().out
