"""Bad input names the file and the line (exit 2); a torn last row is dropped with a warning."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orchestrator.analysis import dataset, handshakes, readers
from orchestrator.analysis.errors import AnalysisInputError
from orchestrator.cli import main
from orchestrator.simulation.synthetic import format_legacy, legacy_rows, write_session


def _legacy(tmp_path: Path, name: str = "id_1_n1.csv", n: int = 3) -> tuple[Path, str]:
    arr, _ = legacy_rows(np.random.default_rng(0), n, 5, 8)
    path = tmp_path / "1" / name
    path.parent.mkdir(parents=True, exist_ok=True)
    text = format_legacy(arr)
    path.write_text(text)
    return path, text


def _session(tmp_path: Path) -> Path:
    truth = write_session(tmp_path, "P01", 9000.0, controllers=("C2",), repetitions=1,
                          handshakes=(2, 2))
    (path,) = truth.path.glob("*-user_study-C2.csv")
    return path


def _analyze_fails(capsys, *paths: Path, extra: tuple[str, ...] = ()) -> str:
    assert main(["analyze", *map(str, paths), "--no-figures", *extra]) == 2
    return capsys.readouterr().err


def test_missing_column_names_the_file_and_the_header_line(tmp_path, capsys):
    path = _session(tmp_path)
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    i = header.index("contact")
    path.write_text("\n".join(",".join(f for k, f in enumerate(ln.split(",")) if k != i)
                              for ln in lines) + "\n")
    err = _analyze_fails(capsys, path.parent)
    assert f"{path}:1:" in err and "missing column 'contact'" in err


def test_non_numeric_cell_in_a_legacy_file_names_line_and_column(tmp_path, capsys):
    path, text = _legacy(tmp_path)
    lines = text.splitlines()
    fields = lines[6].split(", ")
    fields[1] = "abc"
    lines[6] = ", ".join(fields)
    path.write_text("\n".join(lines) + "\n")
    err = _analyze_fails(capsys, tmp_path)
    assert f"{path}:7:" in err and "'FSR2'" in err and "'abc'" in err


def test_non_numeric_cell_in_a_session_file_names_line_and_column(tmp_path, capsys):
    path = _session(tmp_path)
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    row = lines[4].split(",")
    row[header.index("F_h")] = "n/a"
    lines[4] = ",".join(row)
    path.write_text("\n".join(lines) + "\n")
    err = _analyze_fails(capsys, path.parent)
    assert f"{path}:5:" in err and "'F_h'" in err


def test_a_legacy_row_with_a_missing_column_names_its_line(tmp_path, capsys):
    path, text = _legacy(tmp_path)
    lines = text.splitlines()
    lines[3] = lines[3].rsplit(", ", 1)[0]
    path.write_text("\n".join(lines) + "\n")
    err = _analyze_fails(capsys, tmp_path)
    assert f"{path}:4:" in err and "expected 5 fields, found 4" in err


def test_an_empty_file_is_named(tmp_path, capsys):
    _legacy(tmp_path)
    empty = tmp_path / "2" / "id_1_n1.csv"
    empty.parent.mkdir()
    empty.write_text("")
    err = _analyze_fails(capsys, tmp_path)
    assert f"{empty}:1: empty file" in err


def test_mixed_formats_in_one_call_name_both_files(tmp_path, capsys):
    legacy, _ = _legacy(tmp_path / "rig")
    session = _session(tmp_path / "sessions")
    err = _analyze_fails(capsys, legacy, session)
    assert "mixed formats" in err and str(legacy) in err and str(session) in err


def test_a_format_that_contradicts_the_option_is_refused(tmp_path, capsys):
    legacy, _ = _legacy(tmp_path)
    err = _analyze_fails(capsys, legacy, extra=("--format", "session"))
    assert f"{legacy}:1:" in err and "legacy-ros" in err


def test_a_torn_last_legacy_row_is_dropped_with_a_warning(tmp_path):
    path, text = _legacy(tmp_path)
    whole = dataset.legacy_trial(path)
    path.write_text(text + "12.5, 3.")  # the crash cut the row short
    with pytest.warns(readers.TornRowWarning, match=re.escape(f"{path}:{len(whole.F_h) + 1}")):
        torn = dataset.legacy_trial(path)
    np.testing.assert_array_equal(torn.F_h, whole.F_h)
    assert handshakes.segment(torn).count == 3


def test_a_complete_last_row_without_newline_is_kept(tmp_path):
    path, text = _legacy(tmp_path)
    path.write_text(text.rstrip("\n"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        trial = dataset.legacy_trial(path)
    assert len(trial.F_h) == text.count("\n")


def test_a_torn_last_session_row_is_dropped_and_analyze_still_succeeds(tmp_path, capsys):
    path = _session(tmp_path)
    text = path.read_text()
    n = text.count("\n") - 1
    path.write_text(text + "1.5,2.5,0.1,9000,9")
    table = None
    with pytest.warns(readers.TornRowWarning):
        table = readers.read_session_trial(path)
    assert table.n_rows == n
    assert main(["analyze", str(path.parent), "--no-figures", "--out",
                 str(tmp_path / "out")]) == 0
    assert "torn last row dropped" in capsys.readouterr().err


@settings(max_examples=30, deadline=None)
@given(line=st.integers(1, 40), column=st.integers(0, 4),
       bad=st.sampled_from(["x", "1.2.3", "--", "NaN?", "", "12a"]))
def test_any_bad_cell_is_reported_at_its_line(tmp_path_factory, line, column, bad):
    rows = np.column_stack([np.full(40, 1.5), np.full(40, 2.5), np.full(40, 0.5),
                            np.full(40, 9000), np.full(40, 300)])
    lines = format_legacy(rows).splitlines()
    fields = lines[line - 1].split(", ")
    fields[column] = bad
    lines[line - 1] = ", ".join(fields)
    path = tmp_path_factory.mktemp("bad") / "id_1_n1.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(AnalysisInputError) as info:
        dataset.legacy_trial(path)
    assert info.value.line == line
    assert str(info.value).startswith(f"{path}:{line}:")
