"""The bad-protocol corpus: every file gives exit 2, a problem at its expected file:line:col
carrying the expected fragment, and no port is ever opened."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.cli import main
from orchestrator.protocol import ProtocolError, load_protocol

CORPUS = Path(__file__).parent / "data" / "bad_protocols"
FILES = sorted(CORPUS.glob("*.yaml"))
HEADER = re.compile(rb"# expect (\d+):(\d+): (.*)")


def expectation(path: Path) -> tuple[int, int, str]:
    m = HEADER.match(path.read_bytes().split(b"\n", 1)[0])
    assert m, f"{path.name}: first line must be '# expect L:C: fragment'"
    return int(m[1]), int(m[2]), m[3].decode()


def test_corpus_has_at_least_fifty_files_each_with_an_expectation():
    assert len(FILES) >= 50
    for f in FILES:
        expectation(f)


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_bad_protocol_exits_2_with_the_expected_file_line_col(path, capsys):
    line, col, fragment = expectation(path)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err.splitlines()
    want = f"{path}:{line}:{col}: "
    hits = [e for e in err if e.startswith(want) and fragment in e]
    assert hits, f"no line starting {want!r} containing {fragment!r} in:\n" + "\n".join(err)
    for e in err:  # every line has the house format: file:line:col: what; allowed
        assert re.match(rf"{re.escape(str(path))}:\d+:\d+: .+; (allowed|required)", e), e


def test_validate_reports_all_files_in_one_call(capsys):
    good = Path(__file__).parent.parent / "protocols" / "step.yaml"
    assert main(["validate", str(good), *map(str, FILES[:5])]) == 2
    out = capsys.readouterr()
    assert "step.yaml: ok" in out.out
    assert len({line.split(":")[0] for line in out.err.splitlines()}) == 5


def test_loading_the_whole_corpus_never_imports_serial():
    """Run in a fresh interpreter: if the loader could open a port, serial would be loaded."""
    code = (
        "import sys, pathlib\n"
        "from orchestrator.protocol import load_protocol, ProtocolError\n"
        f"for f in sorted(pathlib.Path({str(CORPUS)!r}).glob('*.yaml')):\n"
        "    try:\n"
        "        load_protocol(f)\n"
        "    except ProtocolError:\n"
        "        pass\n"
        "    else:\n"
        "        raise SystemExit(f'{f} loaded')\n"
        "assert 'serial' not in sys.modules, 'serial was imported'\n"
        "print('ok')\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stderr


def test_every_corpus_file_raises_protocol_error_with_problems():
    for f in FILES:
        with pytest.raises(ProtocolError) as exc:
            load_protocol(f)
        assert exc.value.problems, f.name
        assert all(p.line >= 1 and p.col >= 1 for p in exc.value.problems), f.name
