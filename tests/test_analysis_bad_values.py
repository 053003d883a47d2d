"""Impossible values are refused with file:line (exit 2), or dropped and counted with
--keep-going (exit 1); messages never echo raw bytes; --out and --tw are checked first."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from orchestrator.cli import main
from orchestrator.simulation.synthetic import (
    format_legacy,
    legacy_rows,
    write_legacy_study,
    write_session,
)


def _tree(tmp_path: Path) -> Path:
    root = tmp_path / "ctrl"
    write_legacy_study(root, ["1", "2"], controllers=2, repetitions=1, handshakes=(3, 3),
                       rows=(250, 400), seed=4)
    return root


def _set_cell(path: Path, line: int, column: int, text: str) -> None:
    lines = path.read_text().splitlines()
    fields = lines[line - 1].split(", ")
    fields[column] = text
    lines[line - 1] = ", ".join(fields)
    path.write_text("\n".join(lines) + "\n")


def _run(capsys, *args: str) -> tuple[int, str, str]:
    code = main(["analyze", *args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize(("column", "text", "says"), [
    (0, "nan", "'FSR1': nan is not a finite number"),
    (1, "inf", "'FSR2': inf is not a finite number"),
    (1, "-2.5000", "'FSR2': -2.5 is a negative force"),
])
def test_an_impossible_legacy_value_is_refused_at_its_line(tmp_path, capsys, column, text,
                                                           says):
    root = _tree(tmp_path)
    path = root / "2" / "id_1_n1.csv"
    _set_cell(path, 120, column, text)
    code, _, err = _run(capsys, str(root), "--no-figures", "--out", str(tmp_path / "o"))
    assert code == 2
    assert err.startswith(f"handshake analyze: {path}:120: column {says}")
    assert "--keep-going" in err and err.count("\n") == 1


@pytest.mark.parametrize("text", ["25000", "-20", "-40"])
def test_an_unclamped_legacy_reference_is_read_as_recorded_and_flagged(tmp_path, capsys,
                                                                      text):
    """The original rig did not clamp its references (the hand did): its files are analysed
    as recorded, the rows flagged and counted, never refused and never dropped."""
    root = _tree(tmp_path)
    path = root / "2" / "id_1_n1.csv"
    _set_cell(path, 120, 3, text)
    code, out, err = _run(capsys, str(root), "--json", "--no-figures", "--out",
                          str(tmp_path / "o"))
    assert code == 0, err
    summary = json.loads(out)
    assert summary["flagged_rows"] == [{"file": str(path), "rows": 1,
                                        "reason": "q_ref: a closure outside 0-19000 ticks"}]
    assert summary["dropped_rows"] == []
    code, out, _err = _run(capsys, str(root), "--json", "--no-figures", "--keep-going",
                           "--out", str(tmp_path / "k"))
    assert code == 0 and json.loads(out)["handshakes"] == summary["handshakes"]


@pytest.mark.parametrize("text", ["25000", "-40"])
def test_a_session_closure_outside_the_range_stays_refused(tmp_path, capsys, text):
    truth = write_session(tmp_path / "s", "P01", 9000.0, controllers=("C2",), repetitions=1)
    (path,) = truth.path.glob("*-user_study-C2.csv")
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    row = lines[9].split(",")
    row[header.index("q_ref")] = text
    lines[9] = ",".join(row)
    path.write_text("\n".join(lines) + "\n")
    code, _, err = _run(capsys, str(truth.path), "--no-figures", "--out", str(tmp_path / "o"))
    assert code == 2
    assert f"{path}:10: column 'q_ref': {text} is a closure outside 0-19000 ticks" in err


def test_an_impossible_session_value_is_refused_at_its_line(tmp_path, capsys):
    truth = write_session(tmp_path / "s", "P01", 9000.0, controllers=("C2",), repetitions=1)
    (path,) = truth.path.glob("*-user_study-C2.csv")
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    row = lines[9].split(",")
    row[header.index("F_h")] = "-inf"
    lines[9] = ",".join(row)
    path.write_text("\n".join(lines) + "\n")
    code, _, err = _run(capsys, str(truth.path), "--no-figures", "--out", str(tmp_path / "o"))
    assert code == 2
    assert f"{path}:10: column 'F_h': -inf is not a finite number" in err


def test_keep_going_drops_counts_and_reports_bad_rows_then_exits_1(tmp_path, capsys):
    root = _tree(tmp_path)
    path = root / "1" / "id_2_n1.csv"
    for line in (50, 51, 300):
        _set_cell(path, line, 0, "nan")
    _set_cell(path, 60, 2, "-1.0000")
    code, out, err = _run(capsys, str(root), "--json", "--no-figures", "--keep-going",
                          "--out", str(tmp_path / "o"))
    assert code == 1
    summary = json.loads(out)
    assert summary["handshakes"]["mean_force_n"] is not None  # not poisoned by the NaNs
    dropped = {r["reason"]: r["rows"] for r in summary["dropped_rows"]}
    assert dropped == {"FSR1: not finite": 3, "FSR3: a negative force": 1}
    assert f"{path}: 4 row(s) dropped: 3 FSR1: not finite, 1 FSR3: a negative force" in err
    report = (tmp_path / "o" / "report.md").read_text()
    assert "### Rows dropped (`--keep-going`)" in report and "FSR1: not finite | 3" in report


def test_keep_going_skips_an_unreadable_file_lists_it_and_exits_1(tmp_path, capsys):
    root = _tree(tmp_path)
    bad = root / "2" / "id_2_n1.csv"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x1b[31m" + bytes(range(256)) * 4)
    code, _, err = _run(capsys, str(root), "--no-figures", "--out", str(tmp_path / "o"))
    assert code == 2
    assert str(bad) in err and "\x00" not in err and "\x1b" not in err and "\ufffd" not in err
    quoted = err.split(": ", 3)[-1]
    assert len(quoted) < 200  # the quote is cut to 40 characters
    code, out, err = _run(capsys, str(root), "--json", "--no-figures", "--keep-going",
                          "--out", str(tmp_path / "o"))
    assert code == 1
    assert f"  skipped {bad}: " in err
    assert "--keep-going left out 1 file(s)" in err
    summary = json.loads(out)
    assert summary["handshakes"]["n_trials"] == 3
    assert [r["file"] for r in summary["skipped_files"]] == [str(bad)]


def test_a_binary_session_file_is_quoted_not_echoed(tmp_path, capsys):
    path = tmp_path / "trial.csv"
    path.write_bytes(b"FSR1,FSR2,FSR3\n" + b"\xff\xfe\x00\x07\x1b]0;pwned\x07" * 20)
    code, _, err = _run(capsys, str(path), "--no-figures", "--out", str(tmp_path / "o"))
    assert code == 2
    assert str(path) in err
    assert all(ch == "\n" or ch.isprintable() for ch in err)


def test_out_naming_an_existing_file_is_refused_in_one_line(tmp_path, capsys):
    root = _tree(tmp_path)
    taken = tmp_path / "taken.txt"
    taken.write_text("keep me\n")
    code, _, err = _run(capsys, str(root), "--out", str(taken))
    assert code == 2
    assert err == f"handshake analyze: --out {taken} is an existing file; name a folder\n"
    assert taken.read_text() == "keep me\n"


def test_out_that_cannot_be_made_is_refused_in_one_line(tmp_path, capsys):
    root = _tree(tmp_path)
    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / "analysis"
    code, _, err = _run(capsys, str(root), "--out", str(out))
    assert code == 2
    assert err.startswith(f"handshake analyze: --out {out} is not writable (")
    assert err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize("tw", ["-1", "0", "nan", "abc"])
def test_tw_must_be_greater_than_zero(tmp_path, capsys, tw):
    with pytest.raises(SystemExit) as info:
        main(["analyze", str(tmp_path), f"--tw={tw}"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "argument --tw:" in err
    assert ("must be greater than 0 s" in err) or ("is not a number of seconds" in err)


def test_negative_min_handshake_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["analyze", str(tmp_path), "--min-handshake-s", "-0.1"])
    assert info.value.code == 2
    assert "argument --min-handshake-s: must be 0 s or more" in capsys.readouterr().err


def test_a_closure_check_does_not_refuse_separator_rows(tmp_path, capsys):
    arr, truth = legacy_rows(np.random.default_rng(1), 4, 300, 400)
    path = tmp_path / "ctrl" / "1" / "id_1_n1.csv"
    path.parent.mkdir(parents=True)
    path.write_text(format_legacy(arr))
    code, out, _ = _run(capsys, str(tmp_path / "ctrl"), "--json", "--no-figures", "--out",
                        str(tmp_path / "o"))
    assert code == 0 and json.loads(out)["handshakes"]["count"] == truth["count"]


def test_a_broken_manifest_stops_the_run_or_is_skipped_with_keep_going(tmp_path, capsys):
    root = tmp_path / "s"
    good = write_session(root, "P1", 9000.0, controllers=("C1",), repetitions=1)
    bad = write_session(root, "P2", 9000.0, controllers=("C1",), repetitions=1)
    (bad.path / "manifest.json").write_bytes(b"{\"participant\": \x00\xff")
    code, _, err = _run(capsys, str(root), "--no-figures", "--out", str(tmp_path / "o"))
    assert code == 2 and str(bad.path / "manifest.json") in err and "\x00" not in err
    code, out, err = _run(capsys, str(root), "--json", "--no-figures", "--keep-going",
                          "--out", str(tmp_path / "o"))
    assert code == 1
    assert [r["session"] for r in json.loads(out)["sessions"]] == [str(good.path)]
    assert f"  skipped {bad.path}: " in err
