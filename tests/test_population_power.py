"""``handshake study power``: the table, the files and the plot, and one line for bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from orchestrator.cli import main

ROOT = Path(__file__).resolve().parents[1]
STUDY = str(ROOT / "protocols" / "user_study.yaml")


def test_power_grows_with_the_number_of_participants_and_is_written_out(tmp_path, capsys):
    out = tmp_path / "power"
    assert main(["study", "power", STUDY, "--participants", "3,10", "--studies", "6", "-j", "1",
                 "--effect", "Q5:C2-C3", "--effect", "F_h:C2-C3", "--out", str(out),
                 "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["draws"] == "independent"  # a real recruitment's variance, not a balanced one
    rows = {(r["participants"], r["effect"]): r for r in result["rows"]}
    assert set(rows) == {(n, e) for n in (3, 10) for e in ("Q5:C2-C3", "F_h:C2-C3")}
    for e in ("Q5:C2-C3", "F_h:C2-C3"):
        assert rows[(10, e)]["power"] >= rows[(3, e)]["power"]
        assert rows[(10, e)]["ci95_low"] <= rows[(10, e)]["power"] <= rows[(10, e)]["ci95_high"]
    assert rows[(10, "F_h:C2-C3")]["power"] > 0.5
    assert {p.name for p in out.iterdir()} == {"power.csv", "power.json", "power.png"}


@pytest.mark.parametrize("argv, message", [
    (["--participants", "8,x"], "--participants"),
    (["--participants", "8,1000000"], "--participants '8,1000000': each size must be 2 to 999"),
    (["--effect", "Q9:C2-C4"], "Q9 is not a question"),
    (["--effect", "Q1:C2-C9"], "controller C9"),
    (["--effect", "nonsense"], "expected MEASURE:A-B"),
    (["--studies", "0"], "--studies"),
    (["--draws", "balanced"], "--draws"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert main(["study", "power", STUDY, *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_a_protocol_without_a_user_study_is_refused(capsys):
    assert main(["study", "power", str(ROOT / "protocols" / "step.yaml")]) == 2
    assert "no user_study phase" in capsys.readouterr().err
