"""The force map uses every usable session and names the rest; analyze says why a section
is absent instead of dropping it silently."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from orchestrator.cli import main
from orchestrator.simulation.synthetic import pseudorandom_levels, write_session


def _no_q0(folder: Path, q0=None) -> None:
    path = folder / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["q0"] = q0
    path.write_text(json.dumps(manifest))


@pytest.fixture()
def two(tmp_path) -> tuple[Path, Path]:
    good = write_session(tmp_path / "a", "P01", 9000.0, seed=1,
                         pseudorandom=pseudorandom_levels(), pseudorandom_repeats=1)
    bad = write_session(tmp_path / "b", "P01", 9500.0, seed=2,
                        pseudorandom=pseudorandom_levels(), pseudorandom_repeats=1)
    _no_q0(bad.path)
    return good.path, bad.path


def _points(out: str) -> int:
    return int(next(ln for ln in out.splitlines() if ln.startswith("points: ")).split()[1])


def test_force_map_over_a_session_without_q0_uses_the_good_one_and_names_the_other(
        two, tmp_path, capsys):
    good, bad = two
    assert main(["calibrate", "force-map", str(good), "--plot", str(tmp_path / "a.png")]) == 0
    alone = _points(capsys.readouterr().out)
    assert alone >= 3
    assert main(["calibrate", "force-map", str(good), str(bad), "--plot",
                 str(tmp_path / "b.png")]) == 0
    captured = capsys.readouterr()
    assert _points(captured.out) == alone
    assert f"skipped {bad}: no q0 in its manifest (q_ref - q0 is unknown)" in captured.err


def test_force_map_with_no_usable_session_says_why_each_was_skipped(two, tmp_path, capsys):
    _, bad = two
    other = write_session(tmp_path / "c", "P02", 9000.0, controllers=("C1",), repetitions=1)
    assert main(["calibrate", "force-map", str(bad), str(other.path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("handshake calibrate: ")
    assert f"{bad}: no q0 in its manifest" in err
    assert f"{other.path}: no pseudorandom trials" in err
    assert "a cubic needs" not in err


def test_a_zero_q0_is_not_usable_for_the_force_map(two, tmp_path, capsys):
    good, bad = two
    _no_q0(bad, 0)
    assert main(["calibrate", "force-map", str(good), str(bad), "--plot",
                 str(tmp_path / "b.png")]) == 0
    assert f"skipped {bad}: q0 = 0, not a closure at first contact" in capsys.readouterr().err


def test_analyze_says_the_force_map_is_absent_because_no_session_had_q0(two, tmp_path,
                                                                        capsys):
    _, bad = two
    assert main(["analyze", str(bad), "--json", "--no-figures", "--out",
                 str(tmp_path / "o")]) == 0
    s = json.loads(capsys.readouterr().out)
    assert "force_map" not in s
    assert s["absent"]["force_map"].startswith("no session had q0")
    report = (tmp_path / "o" / "report.md").read_text()
    assert "## Not in this report" in report
    assert "- Force map (4.5): no session had q0" in report
    assert ("- Questionnaire (6.1.2): no questionnaire answers (responses files) among the "
            "recordings.") in report


def test_analyze_of_both_sessions_fits_the_force_map_from_the_one_with_q0(two, tmp_path,
                                                                         capsys):
    good, bad = two
    assert main(["analyze", str(bad), str(good), "--json", "--no-figures", "--out",
                 str(tmp_path / "o")]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["force_map"]["points"] >= 3
    assert "force_map" not in s["absent"]
