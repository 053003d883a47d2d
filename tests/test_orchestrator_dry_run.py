"""End-to-end: ``handshake dry-run`` on every shipped protocol, checked through its files.

Each protocol runs once per test session (module fixture) through the production drivers over
the in-process emulators and the simulated participant; the tests read only what a lab would
read afterwards: the session folder.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import itertools
import json
import math
from collections import Counter
from pathlib import Path

import pytest

from hardware.base import MOTOR_TOP_SPEED_TICKS_PER_S
from orchestrator.cli import main as handshake

ROOT = Path(__file__).resolve().parents[1]
PROTOCOLS = ROOT / "protocols"


def _dry_run(protocol: str, participant: str, sessions: Path) -> Path:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = handshake(["dry-run", str(PROTOCOLS / protocol), "--participant", participant,
                          "--sessions", str(sessions), "--quiet"])
    assert code == 0, f"dry run of {protocol} exited {code}"
    path = Path(out.getvalue().strip().splitlines()[-1])
    assert path.is_dir() and path.parent.name == participant
    return path


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _manifest(session: Path) -> dict:
    return json.loads((session / "manifest.json").read_text())


@pytest.fixture(scope="module")
def sessions(tmp_path_factory) -> dict[str, Path]:
    """One dry run of every shipped protocol (q0 first, so later ones reuse it)."""
    root = tmp_path_factory.mktemp("sessions")
    done = {}
    for name in ("calibrate_q0", "step", "pseudorandom", "delay_preference",
                 "fsr_calibration", "user_study", "full_study"):
        done[name] = _dry_run(f"{name}.yaml", "P01", root)
    # a second participant for the "same order for everyone" check (q0 first: pseudorandom
    # refuses a participant without one)
    _dry_run("calibrate_q0.yaml", "P02", root)
    done["pseudorandom_P02"] = _dry_run("pseudorandom.yaml", "P02", root)
    done["user_study_P02"] = _dry_run("user_study.yaml", "P02", root)
    return done


def test_every_shipped_protocol_completes_with_a_manifest_hash_matching_its_file(sessions):
    for name, session in sessions.items():
        m = _manifest(session)
        assert m["status"] == "completed", (name, m.get("reason"))
        copy = (session / "protocol.yaml").read_bytes()
        assert hashlib.sha256(copy).hexdigest() == m["protocol_sha256"]
        original = (PROTOCOLS / f"{m['protocol_name']}.yaml").read_bytes()
        assert copy == original


def test_trial_rows_match_their_duration_at_the_protocol_rate(sessions):
    session = sessions["step"]
    rate = 100.0
    for path in sorted(session.glob("*-step.csv")):
        rows = _rows(path)
        t = [float(r["t"]) for r in rows]
        duration = t[-1] - t[0] + 1 / rate
        assert abs(len(rows) - duration * rate) <= 1
        assert all(abs((b - a) - 1 / rate) < 1e-6 for a, b in zip(t, t[1:], strict=False))


def test_step_trial_holds_8000_then_15000_for_3_s_each_and_starts_and_ends_at_0(sessions):
    for path in sorted(sessions["step"].glob("*-step.csv")):
        rows = _rows(path)
        q_ref = [int(r["q_ref"]) for r in rows]
        assert q_ref[0] == 0 and q_ref[-1] == 0
        levels = [int(r["level"]) for r in rows]
        runs = [(k, sum(1 for _ in g)) for k, g in itertools.groupby(levels)]
        held = [(k, n) for k, n in runs if k != 0]
        assert [k for k, _ in held] == [8000, 15000]
        assert all(abs(n - 300) <= 1 for _, n in held)
        # the command that left the envelope is the level itself, after a ramp at the rate
        # limit (the motor's top speed): 8000 ticks from 0, then 7000 more
        per_tick = MOTOR_TOP_SPEED_TICKS_PER_S / 100.0
        for level, jump in ((8000, 8000), (15000, 7000)):
            at = [q for q, lv in zip(q_ref, levels, strict=True) if lv == level]
            assert sum(1 for q in at if q == level) >= 300 - math.ceil(jump / per_tick) - 1


def test_pseudorandom_levels_are_44_distinct_in_the_seeded_order_for_every_participant(sessions):
    orders = []
    for key in ("pseudorandom", "pseudorandom_P02"):
        m = _manifest(sessions[key])
        trials = [t for t in m["schedule"]["trials"] if t["kind"] == "pseudorandom"]
        assert trials
        for t in trials:
            assert len(t["levels"]) == 44 and len(set(t["levels"])) == 44
        orders.append(trials[0]["levels"])
        files = sorted(sessions[key].glob("*-pseudorandom.csv"))
        assert len(files) == len(trials)
        rows = _rows(files[0])
        seen = []
        for r in rows:
            lv = int(r["level"])
            if lv and (not seen or seen[-1] != lv):
                seen.append(lv)
        assert seen == trials[0]["levels"]
    assert orders[0] == orders[1]


def test_user_study_has_15_trials_each_controller_3_times_and_15_complete_responses(sessions):
    for key in ("user_study", "user_study_P02"):
        session = sessions[key]
        files = sorted(session.glob("*-user_study-C*.csv"))
        assert len(files) == 15
        assert Counter(p.stem.rsplit("-", 1)[1] for p in files) == {
            c: 3 for c in ("C1", "C2", "C3", "C4", "C5")}
        responses = _rows(session / "responses-user_study.csv")
        assert len(responses) == 15
        for r in responses:
            for q in ("Q1", "Q2", "Q3", "Q4", "Q5"):
                assert 1 <= int(r[q]) <= 7
        m = _manifest(session)
        assert m["q0"] is not None
        planned = [t["controller"] for t in m["schedule"]["trials"] if t["kind"] == "user_study"]
        assert [r["controller"] for r in responses] == planned
    a = [r["controller"] for r in _rows(sessions["user_study"] / "responses-user_study.csv")]
    b = [r["controller"] for r in _rows(sessions["user_study_P02"] / "responses-user_study.csv")]
    assert a != b  # seeded per participant


def test_trial_csv_starts_with_the_thesis_columns_and_fsr1_plus_fsr2_is_F_h(sessions):
    path = next(sessions["user_study"].glob("02-*.csv"))
    with path.open() as f:
        header = f.readline().strip().split(",")
    assert header[:5] == ["FSR1", "FSR2", "FSR3", "q_output", "q_ref"]
    rows = _rows(path)
    touching = [r for r in rows if r["contact"] == "1"]
    assert touching, "the simulated participant never touched the hand"
    for r in touching[:200]:
        assert abs(float(r["FSR1"]) + float(r["FSR2"]) - float(r["F_h"])) < 1e-3


def test_q0_calibrated_once_is_reused_by_a_later_protocol_without_calibration(sessions):
    q0 = _manifest(sessions["calibrate_q0"])["q0"]
    assert isinstance(q0, int) and 8000 <= q0 <= 13000
    stored = json.loads((sessions["calibrate_q0"].parent / "q0.json").read_text())["q0"]
    assert stored == q0  # the same simulated hand calibrates to the same q0 every session
    assert _manifest(sessions["delay_preference"])["q0"] == q0


def test_delay_preference_records_the_chosen_delay(sessions):
    session = sessions["delay_preference"]
    m = _manifest(session)
    assert 0.0 <= m["preferred_delay_s"] <= 0.5
    events = [json.loads(line) for line in (session / "journal.jsonl").read_text().splitlines()]
    chosen = [e for e in events if e["event"] == "delay_chosen"]
    assert len(chosen) == 1 and chosen[0]["delay_s"] == m["preferred_delay_s"]
    assert any(e["event"] == "delay_changed" for e in events)


def test_fsr_calibration_records_load_cell_force_beside_the_fsrs(sessions):
    files = sorted(sessions["fsr_calibration"].glob("*-fsr_calibration.csv"))
    assert files
    rows = _rows(files[0])
    loads = [float(r["load_cell_N"]) for r in rows if r["load_cell_N"]]
    assert loads and max(loads) > 5.0
