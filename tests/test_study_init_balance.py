"""``study init`` warns when the number of participants leaves its design unbalanced, and
says which number balances it."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.cli import main
from orchestrator.study.design import balance_warning
from tests.study_helpers import MINI


def _protocol(tmp: Path, controllers: int) -> Path:
    names = ", ".join(f"C{k}" for k in range(1, controllers + 1))
    path = tmp / f"study_{controllers}.yaml"
    path.write_text(MINI.replace("controllers: [C1, C2, C3]", f"controllers: [{names}]"))
    return path


def test_three_participants_for_five_controllers_warn_that_balance_needs_ten(tmp_path: Path,
                                                                             capsys) -> None:
    protocol = _protocol(tmp_path, 5)
    assert main(["study", "init", str(tmp_path / "s"), "--protocol", str(protocol),
                 "--participants", "3"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("warning: a williams design for 5 controllers has 10 rows")
    assert "multiple of 10 participants" in err and "10 would balance it: add 7" in err


@pytest.mark.parametrize(("design", "controllers", "n"), [("williams", 5, 10),
                                                          ("williams", 4, 8),
                                                          ("latin", 5, 5),
                                                          ("shuffled", 5, 3)])
def test_a_balanced_roster_gets_no_warning(tmp_path: Path, capsys, design: str,
                                           controllers: int, n: int) -> None:
    protocol = _protocol(tmp_path, controllers)
    assert main(["study", "init", str(tmp_path / "s"), "--protocol", str(protocol),
                 "--participants", str(n), "--design", design]) == 0
    assert "warning" not in capsys.readouterr().err


def test_the_number_that_balances_is_the_next_multiple_of_the_rows() -> None:
    assert balance_warning("williams", 4, 6) is not None
    assert "8 would balance it: add 2" in (balance_warning("williams", 4, 6) or "")
    assert "12 would balance it: add 1" in (balance_warning("latin", 3, 11) or "")
    assert balance_warning("latin", 3, 12) is None
