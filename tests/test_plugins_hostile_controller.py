"""Whatever a plug-in controller returns passes the safety envelope, and it has no other path
to the hand: NaN, inf, a negative force, a force far above the range, an exception, or a
one-second stall inside a tick — in every case the hand is opened and the reason recorded,
naming the controller's package and version."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from tests.plugin_dists import ROOT, handshake, make_dist

PROTOCOL = """\
name: hostile
controllers:
  H: {{type: hostile, behaviour: {behaviour}, returns: {returns}}}
phases:
  - {{kind: calibrate_q0, mode: hand_size, hand_size: 3}}
  - {{kind: user_study, controllers: [H], repetitions: 1, order: fixed, max_trial_s: 30}}
"""
H = "controller H (type 'hostile' from hostile-lab 1.0)"
EXPECTED = {
    "nan": f"{H} returned F_r = nan",
    "inf": f"{H} returned F_r = inf",
    "negative": f"{H} returned F_r = -25.0",
    "huge": f"{H} returned F_r = 1000000000.0",
    "raises": f"{H} raised RuntimeError in step at hostile_controller.py:",
    "sleeps": f"{H} stuck in step for 0.",  # the watchdog, mid-stall
}
EXPECTED_CLOSURE = {  # the same nonsense from a controller that returns a closure
    "nan": f"{H} returned q_ref = nan",
    "inf": f"{H} returned q_ref = inf",
    "negative": f"{H} returned q_ref = -25.0",
    "huge": f"{H} returned q_ref = 1000000000.0",
}
CASES = [("force", b, EXPECTED[b]) for b in sorted(EXPECTED)] + [
    ("closure", b, EXPECTED_CLOSURE[b]) for b in sorted(EXPECTED_CLOSURE)]


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    source = (ROOT / "tests" / "data" / "plugins" / "hostile_controller.py").read_text()
    return make_dist(tmp_path_factory.mktemp("site"), "hostile-lab",
                     {"handshake.controllers": {"hostile": "hostile_controller:HOSTILE"}},
                     {"hostile_controller.py": source})


@pytest.mark.parametrize(("returns", "behaviour", "expected"), CASES,
                         ids=[f"{r}-{b}" for r, b, _ in CASES])
def test_a_hostile_controller_opens_the_hand_and_the_reason_is_recorded(
    returns: str, behaviour: str, expected: str, site: Path, tmp_path: Path
) -> None:
    protocol = tmp_path / "hostile.yaml"
    protocol.write_text(PROTOCOL.format(behaviour=behaviour, returns=returns))
    args = ["dry-run", str(protocol), "--participant", "H01", "--sessions",
            str(tmp_path / "s"), "--quiet"]
    if behaviour == "sleeps":  # a stall is only real on the wall clock
        args.append("--realtime")
    proc = handshake(args, pythonpath=site)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    session = Path(proc.stdout.strip().splitlines()[-1])
    manifest = json.loads((session / "manifest.json").read_text())
    assert manifest["status"] == "aborted" and manifest["hand_opened"] is True
    assert expected in manifest["reason"], manifest["reason"]
    journal = [json.loads(x) for x in (session / "journal.jsonl").read_text().splitlines()]
    event = "plugin_stalled" if behaviour == "sleeps" else "trip"
    trips = [e for e in journal if e["event"] == event]
    assert len(trips) == 1 and expected in trips[0]["reason"]  # its own event
    ended = journal[-1]
    assert ended["event"] == "run_ended" and expected in ended["reason"]
    assert ended["source"] == "safety"
    rows = list(csv.DictReader((session / "02-user_study-H.csv").open()))
    if behaviour == "sleeps":  # the stuck tick is never written; its stack is in the session
        assert "hostile_controller.py" in (session / "traceback.txt").read_text()
        assert manifest["traceback"] == "traceback.txt"
    else:
        in_contact = [r for r in rows if r["contact"] == "1"]
        assert in_contact, "the controller never ran"
        # from the faulty tick on, every command that left the envelope was 0 (open)
        first = rows.index(in_contact[0])
        assert all(r["q_ref"] == "0" for r in rows[first:]), [r["q_ref"] for r in rows[first:]]
    if behaviour == "sleeps":  # opened while the controller still slept, not after its 1 s
        stalled = trips[0]
        stuck_s = float(stalled["reason"].split(" for ")[1].split(" s")[0])
        # the guardian's heartbeat bound (0.15 s) comes before the tick watchdog's (0.25 s)
        assert 0.15 <= stuck_s < 0.5, stalled["reason"]


@pytest.mark.parametrize("command", ["validate", "dry-run"])
def test_a_controller_that_cannot_be_built_is_a_protocol_problem_before_any_port_opens(
    command: str, site: Path, tmp_path: Path
) -> None:
    protocol = tmp_path / "hostile.yaml"
    protocol.write_text(PROTOCOL.format(behaviour="unbuildable", returns="force"))
    args = [command, str(protocol)]
    if command == "dry-run":
        args += ["--participant", "H01", "--sessions", str(tmp_path / "s"), "--quiet"]
    proc = handshake(args, pythonpath=site)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[0] == (
        f"{protocol}:3:6: controller H (type 'hostile' from package 'hostile-lab') cannot be "
        "built: OSError: gains.csv: no such file; allowed: the parameters its type accepts "
        "(`handshake plugins` lists the types)")
    assert not (tmp_path / "s").exists()
