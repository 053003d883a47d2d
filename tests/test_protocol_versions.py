"""Sessions of two versions (SHA-256) of one protocol: `analyze` and `study analyze` refuse to
pool them silently, say how to pick one with --protocol-sha or pool them with
--allow-mixed-protocols, and each suggestion works."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from orchestrator.cli import main as handshake
from orchestrator.simulation.synthetic import write_session
from tests.study_helpers import MINI, make_study

SHA_A, SHA_B = "a1" * 32, "b2" * 32


def _run(capsys, *args: str) -> tuple[int, str, str]:
    capsys.readouterr()
    code = handshake(list(args))
    c = capsys.readouterr()
    return code, c.out, c.err


@pytest.fixture()
def two_versions(tmp_path) -> Path:
    """P1, P2 under version A of protocol 'study', P3 under version B."""
    root = tmp_path / "sessions"
    for i, p in enumerate(["P1", "P2", "P3"]):
        t = write_session(root, p, 9000.0, seed=i, controllers=("C1", "C2", "C3"),
                          repetitions=1, handshakes=(3, 5))
        manifest = json.loads((t.path / "manifest.json").read_text())
        manifest["protocol_sha256"] = SHA_B if p == "P3" else SHA_A
        (t.path / "manifest.json").write_text(json.dumps(manifest))
    return root


def test_analyze_protocol_name_alone_cannot_split_versions_and_says_how(two_versions, tmp_path,
                                                                       capsys):
    code, _, err = _run(capsys, "analyze", str(two_versions), "--protocol", "study",
                        "--no-figures", "--out", str(tmp_path / "o"))
    assert code == 2
    assert "2 versions of protocol 'study'" in err
    assert f"--protocol-sha {SHA_A[:8]}" in err and "--allow-mixed-protocols" in err


@pytest.mark.parametrize("sha, used", [(SHA_A[:8], ["P1", "P2"]), (SHA_B[:12], ["P3"]),
                                       (SHA_A.upper(), ["P1", "P2"])])
def test_analyze_picks_one_version_by_its_sha(two_versions, tmp_path, capsys, sha, used):
    code, out, _ = _run(capsys, "analyze", str(two_versions), "--protocol", "study",
                        "--protocol-sha", sha, "--json", "--no-figures", "--out",
                        str(tmp_path / "o"))
    assert code == 0
    s = json.loads(out)
    assert [r["participant"] for r in s["sessions"]] == used
    assert all(f"not --protocol-sha {sha.lower()}" in r["reason"] for r in s["skipped_sessions"])


def test_analyze_pools_versions_when_asked(two_versions, tmp_path, capsys):
    code, out, _ = _run(capsys, "analyze", str(two_versions), "--allow-mixed-protocols",
                        "--json", "--no-figures", "--out", str(tmp_path / "o"))
    assert code == 0
    assert [r["participant"] for r in json.loads(out)["sessions"]] == ["P1", "P2", "P3"]


@pytest.mark.parametrize("bad", ["a1a", "xyz12345", "a" * 65])
def test_a_sha_that_is_not_hex_digits_is_refused_by_the_parser(two_versions, capsys, bad):
    with pytest.raises(SystemExit) as exc:
        handshake(["analyze", str(two_versions), "--protocol-sha", bad])
    assert exc.value.code == 2
    assert "is not the start of a SHA-256" in capsys.readouterr().err


def test_study_analyze_after_an_accepted_protocol_change(tmp_path, capsys):
    folder, protocol = make_study(tmp_path, 4)
    for _ in range(2):
        assert handshake(["study", "next", str(folder), "--dry-run"]) == 0
    protocol.write_text(MINI.replace("max_trial_s: 6", "max_trial_s: 5"))
    assert handshake(["study", "next", str(folder), "--dry-run", "--accept-protocol-change",
                      "shorter trials"]) == 0
    assert handshake(["study", "next", str(folder), "--dry-run"]) == 0

    code, _, err = _run(capsys, "study", "analyze", str(folder))
    assert code == 2 and err.count("\n") == 1
    suggested = re.findall(r"--protocol-sha ([0-9a-f]{8})", err)
    assert suggested and "--allow-mixed-protocols" in err
    shas: dict[str, set[str]] = {}
    for m in (folder / "sessions").glob("*/*/manifest.json"):
        shas.setdefault(json.loads(m.read_text())["protocol_sha256"][:8], set()).add(
            m.parent.parent.name)
    assert shas == {suggested[0]: {"P01", "P02"}, **{k: v for k, v in shas.items()
                                                    if k != suggested[0]}}
    assert sorted(map(len, shas.values())) == [2, 2]

    for sha in shas:
        code, out, err = _run(capsys, "study", "analyze", str(folder), "--protocol-sha", sha,
                              "--json", "--out", str(tmp_path / sha))
        assert code == 0, err
        s = json.loads(out)
        assert s["participants_used"] == sorted(shas[sha])
        assert {e["participant"] for e in s["excluded"]} == {"P01", "P02", "P03",
                                                             "P04"} - shas[sha]
        assert all("not --protocol-sha" in e["reason"] for e in s["excluded"])
    code, out, _ = _run(capsys, "study", "analyze", str(folder), "--allow-mixed-protocols",
                        "--json", "--out", str(tmp_path / "pooled"))
    assert code == 0
    assert json.loads(out)["participants_used"] == ["P01", "P02", "P03", "P04"]


def test_study_analyze_include_aborted_takes_a_participant_whose_session_ended_early(
        tmp_path, capsys):
    from orchestrator.study.roster import load_study
    from orchestrator.study.sessions import run_next_simulated
    from orchestrator.study.state import next_participant, participant_states
    from tests.test_study_workflow import EmergencyOperator

    folder, _ = make_study(tmp_path, 2)
    study = load_study(folder)
    ran = run_next_simulated(study, next_participant(participant_states(study)),
                             agent_factory=EmergencyOperator)
    assert ran.status == "aborted"
    assert handshake(["study", "next", str(folder), "--dry-run", "--participant", "P02"]) == 0
    code, out, _ = _run(capsys, "study", "analyze", str(folder), "--json", "--out",
                        str(tmp_path / "a"))
    assert code == 0
    s = json.loads(out)
    assert s["participants_used"] == ["P02"] and s["excluded"][0]["participant"] == "P01"
    code, out, _ = _run(capsys, "study", "analyze", str(folder), "--include-aborted", "--json",
                        "--out", str(tmp_path / "b"))
    assert code == 0
    s = json.loads(out)
    assert s["participants_used"] == ["P01", "P02"]
    assert [r["status"] for r in s["sessions"]] == ["aborted", "completed"]
