"""Bad input to ``handshake study``: exit 2, one line naming what and where (file:line:col
for the roster), and nothing written: no session folder, no journal line, no lock."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from orchestrator.cli import main as handshake
from tests.study_helpers import make_study, tree


def _line_of(text: str, needle: str, nth: int = 0) -> int:
    return [i for i, line in enumerate(text.splitlines(), 1) if needle in line][nth]


def _refused(args: list[str], folder: Path, capsys) -> str:
    before = tree(folder)
    capsys.readouterr()
    assert handshake(args) == 2
    err = capsys.readouterr().err.strip()
    assert err and "Traceback" not in err
    assert tree(folder) == before, "a refused command wrote something"
    return err


def test_init_refuses_a_folder_that_already_holds_a_study(tmp_path, capsys):
    folder, protocol = make_study(tmp_path)
    err = _refused(["study", "init", str(folder), "--protocol", str(protocol),
                    "--participants", "4"], folder, capsys)
    assert "already holds a study" in err


def test_init_writes_nothing_for_a_broken_protocol(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nphases: [{kind: user_study, controllers: [C9]}]\n")
    assert handshake(["study", "init", str(tmp_path / "s"), "--protocol", str(bad),
                      "--participants", "2"]) == 2
    assert re.search(r"bad\.yaml:\d+:\d+: ", capsys.readouterr().err)
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("command", [["next", "--dry-run", "--participant", "P77"],
                                     ["withdraw", "P77", "--reason", "ill"]])
def test_an_unknown_participant_id_is_refused(tmp_path, capsys, command):
    folder, _ = make_study(tmp_path)
    err = _refused(["study", command[0], str(folder), *command[1:]], folder, capsys)
    assert "no participant 'P77'" in err and "P01" in err


@pytest.mark.parametrize(("edit", "needle", "message"), [
    (lambda t: t.replace("id: P02", "id: P01"), "id: P01", "duplicate participant id 'P01'"),
    (lambda t: t.replace("id: P02", "id: P 02"), "id: P 02", "participant id 'P 02' is malformed"),
])
def test_a_hand_edited_roster_with_a_bad_id_names_file_line_col(tmp_path, capsys, edit, needle,
                                                                message):
    folder, _ = make_study(tmp_path)
    roster = folder / "study.yaml"
    text = edit(roster.read_text())
    roster.write_text(text)
    err = _refused(["study", "status", str(folder)], folder, capsys)
    line = _line_of(text, needle, -1)
    col = text.splitlines()[line - 1].index("P") + 1
    assert err.splitlines() == [f"{roster}:{line}:{col}: " + err.split(": ", 1)[1]]
    assert message in err


def test_an_unknown_controller_in_an_order_names_its_position(tmp_path, capsys):
    folder, _ = make_study(tmp_path)
    roster = folder / "study.yaml"
    text = roster.read_text()
    p02 = _line_of(text, "id: P02")
    lines = text.splitlines()
    order_line = next(i for i in range(p02, len(lines)) if "order: [" in lines[i])
    first = lines[order_line][lines[order_line].index("[") + 1:].split(",")[0]
    lines[order_line] = lines[order_line].replace(f"[{first},", "[C9,")
    roster.write_text("\n".join(lines) + "\n")
    err = _refused(["study", "next", str(folder), "--dry-run"], folder, capsys)
    col = lines[order_line].index("C9") + 1
    assert err == (f"{roster}:{order_line + 1}:{col}: P02: unknown controller 'C9' in the "
                   "order; allowed: C1, C2, C3")


def test_an_order_edited_after_freezing_is_refused_until_its_hash_is_deleted(tmp_path, capsys):
    folder, _ = make_study(tmp_path)
    roster = folder / "study.yaml"
    text = roster.read_text()
    order = re.search(r"id: P01\n  status: active\n  order: \[(.*)\]", text)[1].split(", ")
    swapped = ", ".join([order[1], order[0], order[2]])
    text = text.replace(f"order: [{', '.join(order)}]", f"order: [{swapped}]", 1)
    roster.write_text(text)
    err = _refused(["study", "status", str(folder)], folder, capsys)
    assert "P01: the order was edited after it was frozen" in err
    assert err.startswith(f"{roster}:{_line_of(text, swapped)}:")
    # deleting the hash accepts the edit; the next writer journals it
    roster.write_text(re.sub(r"(id: P01\n(?:  .*\n){2})  order_sha256: .*\n", r"\1", text))
    assert handshake(["study", "withdraw", str(folder), "P03", "--reason", "test"]) == 0
    events = [json.loads(x) for x in (folder / "journal.jsonl").read_text().splitlines()]
    accepted = [e for e in events if e["event"] == "order_edit_accepted"]
    assert accepted and accepted[0]["participant"] == "P01"
    assert accepted[0]["order"] == [order[1], order[0], order[2]]
    assert "order_sha256" in roster.read_text().split("id: P02")[0]


def test_a_changed_protocol_is_refused_and_accepted_with_a_reason(tmp_path, capsys):
    folder, protocol = make_study(tmp_path)
    old = json.loads((folder / "journal.jsonl").read_text().splitlines()[0])["sha256"]
    protocol.write_text(protocol.read_text().replace("max_trial_s: 6", "max_trial_s: 5"))
    for command in (["next", "--dry-run"], ["dry-run", "-j", "2"]):
        err = _refused(["study", command[0], str(folder), *command[1:]], folder, capsys)
        assert err.startswith(f"{protocol}: its SHA-256") and "--accept-protocol-change" in err
        assert len(err.splitlines()) == 1
    assert handshake(["study", "next", str(folder), "--dry-run", "--accept-protocol-change",
                      "trials shortened to 5 s"]) == 0
    events = [json.loads(x) for x in (folder / "journal.jsonl").read_text().splitlines()]
    change = next(e for e in events if e["event"] == "protocol_change_accepted")
    assert change["old_sha256"] == old and change["new_sha256"] != old
    assert change["reason"] == "trials shortened to 5 s"
    assert change["new_sha256"] in (folder / "study.yaml").read_text()


def test_next_without_ports_or_dry_run_says_what_it_needs(tmp_path, capsys):
    folder, _ = make_study(tmp_path)
    err = _refused(["study", "next", str(folder)], folder, capsys)
    assert "--hand PORT --sensors PORT" in err and "--dry-run" in err


def test_next_on_the_rig_with_absent_ports_is_refused_before_any_port_opens(tmp_path, capsys):
    folder, _ = make_study(tmp_path)
    missing = tmp_path / "no-such-tty"
    before = tree(folder)
    capsys.readouterr()
    assert handshake(["study", "next", str(folder), "--hand", f"{missing}0",
                      "--sensors", f"{missing}1"]) == 2
    err = capsys.readouterr().err
    assert f"{missing}0 does not exist" in err and "no port was opened" in err
    assert tree(folder) == before


@pytest.mark.parametrize(("edit", "needle", "message"), [
    (lambda t: t.replace("trials_per_participant: 4", "trials_per_participant: abc"),
     "trials_per_participant: abc",
     "design.trials_per_participant must be a whole number (0 or more); it is a string ('abc')"),
    (lambda t: t + "protocol_history: notalist\n", "protocol_history: notalist",
     "protocol_history must be a list of {sha256, until_utc, reason} entries; it is a string "
     "('notalist')"),
    (lambda t: t.replace("seed: null", "seed: [1]"), "seed: [1]",
     "design.seed must be a whole number or null; it is a list"),
])
@pytest.mark.parametrize("command", ["status", "analyze"])
def test_a_hand_edited_roster_field_of_the_wrong_kind_names_file_line_col(
        tmp_path, capsys, edit, needle, message, command):
    folder, _ = make_study(tmp_path)
    roster = folder / "study.yaml"
    text = edit(roster.read_text())
    roster.write_text(text)
    err = _refused(["study", command, str(folder)], folder, capsys)
    line = _line_of(text, needle)
    col = text.splitlines()[line - 1].index(needle.split(": ")[1]) + 1
    assert len(err.splitlines()) == 1
    assert err.startswith(f"{roster}:{line}:{col}: {message}")


def test_init_refuses_a_protocol_without_a_user_study_phase(tmp_path, capsys):
    root = Path(__file__).resolve().parents[1]
    assert handshake(["study", "init", str(tmp_path / "s"), "--protocol",
                      str(root / "protocols" / "step.yaml"), "--participants", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no user_study phase" in err
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize(("argv", "message"), [
    (["power", "protocols/user_study.yaml", "-j", "0"], "argument -j/--jobs: 0 is out of range; "
     "allowed: 1 to 64"),
    (["dry-run", "DIR", "-j", "0"], "argument -j/--jobs: 0 is out of range; allowed: 1 to 64"),
    (["dry-run", "DIR", "-j", "many"], "argument -j/--jobs: 'many' is not a whole number"),
    (["init", "DIR", "--protocol", "p.yaml", "--participants", "1000000"],
     "argument --participants: 1000000 is out of range; allowed: 1 to 999"),
])
def test_out_of_range_numbers_are_refused_by_the_parser(tmp_path, capsys, argv, message):
    argv = [str(tmp_path / "s") if a == "DIR" else a for a in argv]
    with pytest.raises(SystemExit) as stop:
        handshake(["study", *argv])
    assert stop.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("step", ["status", "next", "withdraw", "dry-run", "analyze"])
def test_every_study_step_says_what_its_dir_is(capsys, step):
    with pytest.raises(SystemExit):
        handshake(["study", step, "--help"])
    assert "the study folder (made by `handshake study init`" in capsys.readouterr().out
