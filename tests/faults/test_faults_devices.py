"""One test per device fault, on dry runs through the emulators with ``fault://`` ports: the
hand opens (or the open is tried, and tried again after a reconnect), the session ends with a
reason that names the fault, every file parses, every sample before the fault is on disk, and
``handshake resume`` finishes the same schedule."""

from __future__ import annotations

import pytest

from hardware.sim.faults import OverCurrent, Squeeze
from orchestrator.phases.step import StepTrial
from orchestrator.protocol.registry import registry
from tests.faults.harness import (
    FaultAt,
    check_contiguous,
    check_files_parse,
    events,
    manifest,
    resume_completes,
    run_faulty,
)

RATE = 100.0


def _aborted(rig, *words: str) -> dict:
    m = manifest(rig.session)
    assert m["status"] == "aborted"
    for w in words:
        assert w in m["reason"], m["reason"]
    return m


def _trial_rows(rig, trial: int) -> list[dict]:
    files = check_files_parse(rig.session)
    name = next(n for n in files if n.startswith(f"{trial:02d}-") and "interrupted" not in n)
    return files[name]


def test_hand_port_vanishing_mid_trial_aborts_and_the_open_is_sent_again_after_reconnect(
    tmp_path,
):
    def pull_and_replug(rig):
        rig.hand_plan.vanish()
        rig.hand_plan.at(rig.clock.now() + 0.05, rig.hand_plan.replug)  # re-enumerates

    fault = FaultAt(2, 0.8, pull_and_replug)
    rig = run_faulty(tmp_path, [fault])
    m = _aborted(rig, "SoftHand", "went away")
    tried = rig.opens_after(fault.perf)
    assert [e.delivered for e in tried][:1] == [False]  # the loop's open hit the dead port
    assert any(e.delivered for e in tried)  # ... and the reconnected port carried it
    assert events(rig.session, "reconnected_and_opened")
    assert m["hand_opened"] is True
    check_contiguous(_trial_rows(rig, 2), RATE, fault.t)
    resume_completes(rig.session, interrupted=2)


def test_hand_port_gone_for_good_records_the_failed_reconnect(tmp_path):
    fault = FaultAt(1, 0.5, lambda rig: rig.hand_plan.vanish())
    rig = run_faulty(tmp_path, [fault])
    m = _aborted(rig, "SoftHand", "went away")
    assert rig.opens_after(fault.perf), "no open command was attempted"
    assert events(rig.session, "open_failed") and events(rig.session, "reconnect_failed")
    assert m["hand_opened"] is False
    check_contiguous(_trial_rows(rig, 1), RATE, fault.t)
    resume_completes(rig.session, interrupted=1)


def test_board_port_vanishing_mid_trial_aborts_with_the_hand_opened(tmp_path):
    fault = FaultAt(2, 0.6, lambda rig: rig.board_plan.vanish())
    rig = run_faulty(tmp_path, [fault])
    m = _aborted(rig, "FSR board", "went away")
    assert [e.delivered for e in rig.opens_after(fault.perf)][:1] == [True]
    assert m["hand_opened"] is True
    check_contiguous(_trial_rows(rig, 2), RATE, fault.t)
    resume_completes(rig.session, interrupted=2)


def test_hand_that_stops_answering_aborts_after_its_retries_and_reconnect_is_tried(tmp_path):
    fault = FaultAt(2, 0.5, lambda rig: rig.hand_plan.silence(block=True))
    rig = run_faulty(tmp_path, [fault])
    _aborted(rig, "SoftHand", "no answer")
    assert rig.opens_after(fault.perf), "no open command reached the wire"
    assert events(rig.session, "reconnect_failed")
    check_contiguous(_trial_rows(rig, 2), RATE, fault.t - 1 / RATE)
    resume_completes(rig.session, interrupted=2)


def test_hand_current_over_the_limit_trips_and_opens(tmp_path):
    def jam(rig):
        rig.rig.hand = OverCurrent(rig.world, t_from=1e9, current_ma=900)
        rig.extra["jam"] = rig.rig.hand

    def start_jam(rig):
        rig.extra["jam"].t_from = rig.clock.now()

    fault = FaultAt(2, 0.7, start_jam)
    rig = run_faulty(tmp_path, [fault], physics=jam)
    m = _aborted(rig, "motor current 900 mA above the 740")
    assert rig.opens_after(fault.perf)[0].delivered
    assert m["hand_opened"] is True
    check_contiguous(_trial_rows(rig, 2), RATE, fault.t)
    resume_completes(rig.session, interrupted=2)


def test_F_h_over_the_limit_trips_and_opens(tmp_path):
    def grip(rig):
        rig.rig.sensors = Squeeze(rig.world, t_from=1e9, counts=(900, 900, 0))
        rig.extra["grip"] = rig.rig.sensors

    def squeeze(rig):
        rig.extra["grip"].t_from = rig.clock.now()

    fault = FaultAt(3, 0.4, squeeze)
    rig = run_faulty(tmp_path, [fault], physics=grip)
    m = _aborted(rig, "F_h", "above the 80 N limit")
    assert rig.opens_after(fault.perf)[0].delivered
    assert m["hand_opened"] is True
    check_contiguous(_trial_rows(rig, 3), RATE, fault.t)
    resume_completes(rig.session, interrupted=3)


class _BrokenStep(StepTrial):
    """A step trial with a bug that shows 0.5 s in."""

    def on_tick(self, rec):
        if rec.inputs.t - self.t_start >= 0.5:
            raise RuntimeError("bug in the step phase")
        return super().on_tick(rec)


def test_exception_inside_a_phase_aborts_with_its_name_and_opens(tmp_path, monkeypatch):
    step = registry().phase("step")
    monkeypatch.setattr(step, "handler", _BrokenStep)
    rig = run_faulty(tmp_path, [])
    assert rig.error is None  # one line and the session's end, not an escaping traceback
    m = _aborted(rig, "raised RuntimeError in on_tick at", "bug in the step phase")
    assert m["hand_opened"] is True
    assert "bug in the step phase" in (rig.session / "traceback.txt").read_text()
    rows = _trial_rows(rig, 1)
    check_contiguous(rows, RATE, float(rows[0]["t"]) + 0.5)
    monkeypatch.setattr(step, "handler", StepTrial)
    resume_completes(rig.session, interrupted=1)


@pytest.mark.parametrize("kind", ["silent", "garbage"])
def test_sensor_loss_suspends_and_waits_for_the_operator(tmp_path, kind):
    """The board goes quiet (or sends only bit-flipped frames) with its port open: the trial
    is suspended with the hand open; nothing goes on until the operator confirms, and a
    confirmation while the board is still quiet is refused."""
    def lose(rig):
        if kind == "silent":
            rig.board_plan.silence()
        else:
            rig.board_plan.corrupt(seconds=1e9, flip_rate=0.3)

    fault = FaultAt(2, 0.6, lose)
    seen = []

    def operator_at_the_rig(rig, orch, rec):
        if orch.sub_state != "suspended":
            return
        seen.append((rec.inputs.t, rec.q_ref))
        waited = rec.inputs.t - seen[0][0]
        if 1.0 <= waited < 1.0 + 1 / RATE:
            orch.inputs.send("confirm")  # too early: the board is still quiet
        if waited >= 3.0:
            rig.board_plan.recover()
        if waited >= 3.5:
            rig.operator.hold = False  # the operator looks, and confirms

    rig = run_faulty(tmp_path, [fault], hold=True, each_tick=operator_at_the_rig)
    m = manifest(rig.session)
    assert m["status"] == "completed", m["reason"]
    assert events(rig.session, "trial_suspended")[0]["trial"] == 2
    assert "sensor heartbeat" in events(rig.session, "trial_suspended")[0]["reason"]
    assert events(rig.session, "start_refused"), "an early confirm was not refused"
    assert seen and all(q == 0 for _, q in seen), "the hand was not open while suspended"
    assert seen[-1][0] - seen[0][0] >= 3.5, "the trial went on without the operator"
    confirmed = events(rig.session, "suspension_confirmed")
    back = events(rig.session, "sensor_back")
    assert len(confirmed) == 1 and back and confirmed[0]["t"] > back[0]["t"]
    files = check_files_parse(rig.session)
    assert "02-step-interrupted-1.csv" in files and "02-step.csv" in files
    check_contiguous(files["02-step-interrupted-1.csv"], RATE, fault.t)
    assert sorted(m["completed_trials"]) == [1, 2, 3]
    assert events(rig.session, "sensor_lost")
