"""The machine tells its listener where the run is through its own callbacks (the states'
``on_enter``, the transitions' ``before``) and asks it through guards (``conditions``): the
orchestrator never parses a state's name."""

from __future__ import annotations

from pathlib import Path

from orchestrator.protocol import load_protocol
from orchestrator.protocol.schedule import build_schedule
from orchestrator.run.machine import RunModel, build_machine

PROTOCOLS = Path(__file__).resolve().parents[1] / "protocols"


class Listener:
    """Records what the machine says, and answers its guards."""

    def __init__(self) -> None:
        self.heard: list[tuple] = []
        self.sensor = True
        self.paused = False

    def before_change(self, source: str, dest: str, trigger: str) -> None:
        self.heard.append(("before", trigger))

    def trial_left(self, completed: bool) -> None:
        self.heard.append(("left", completed))

    def trial_entered(self, index: int) -> None:
        self.heard.append(("trial", index))

    def entered(self, sub: str) -> None:
        self.heard.append(("sub", sub))

    def run_stopped(self, final: bool) -> None:
        self.heard.append(("stopped", final))

    def after_change(self, source: str, dest: str, trigger: str) -> None:
        self.heard.append(("after", trigger))

    def sensor_present(self) -> bool:
        return self.sensor

    def not_paused(self) -> bool:
        return not self.paused


def _machine(name: str) -> tuple[RunModel, Listener]:
    protocol = load_protocol(PROTOCOLS / name)
    listener = Listener()
    model = RunModel(listener=listener)
    build_machine(build_schedule(protocol, "P01").trials, model, protocol.kind_of)
    return model, listener


def test_each_change_is_heard_in_order_with_the_trial_and_sub_state_entered():
    model, heard = _machine("step.yaml")
    model.go()
    model.begin()
    model.finish()
    assert heard.heard[:4] == [("before", "go"), ("trial", 1), ("sub", "ready"), ("after", "go")]
    assert heard.heard[4:7] == [("before", "begin"), ("sub", "running"), ("after", "begin")]
    # finishing leaves the trial completed before the next one is entered
    assert heard.heard[7:10] == [("before", "finish"), ("left", True), ("trial", 2)]


def test_a_suspend_leaves_the_trial_incomplete_and_the_emergency_stops_without_closing_it():
    model, heard = _machine("step.yaml")
    model.go()
    model.begin()
    model.suspend()
    assert ("left", False) in heard.heard and heard.heard[-2] == ("sub", "suspended")
    model.retry()
    model.begin()
    heard.heard.clear()
    model.emergency()
    model.halt()
    assert ("left", True) not in heard.heard and ("left", False) not in heard.heard
    assert [h for h in heard.heard if h[0] == "stopped"] == [("stopped", False),
                                                              ("stopped", True)]
    assert model.state == "aborted"


def test_the_guards_keep_a_trial_from_starting_while_paused_or_without_sensor_frames():
    model, heard = _machine("step.yaml")
    model.go()
    heard.paused = True  # (a queued machine's trigger returns True even when a guard says no)
    model.begin()
    assert model.state.endswith(".ready")
    heard.paused, heard.sensor = False, False
    model.begin()
    assert model.state.endswith(".ready")
    heard.sensor = True
    model.begin()
    assert model.state.endswith(".running")
    model.suspend()
    heard.sensor = False
    model.retry()
    assert model.state.endswith(".suspended")
    heard.sensor, heard.paused = True, True  # a paused run may still redo its trial
    model.retry()
    assert model.state.endswith(".ready")
