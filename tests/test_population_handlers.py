"""The fast path runs each kind's own handler: a plug-in kind and a plug-in controller get the
fast path and ``study power`` without the core knowing them, the fast path ends their trials
when a dry run does, and both paths count handshakes with the one ``HandshakeCounter``."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from orchestrator import api
from orchestrator.analysis import dataset
from orchestrator.cli import main
from orchestrator.protocol import load_protocol
from orchestrator.simulation import population
from orchestrator.simulation.fastsim import FastSession
from tests.plugin_dists import EXAMPLE, ensure_example_installed, handshake, make_dist

PROTOCOL = EXAMPLE / "force_matching.yaml"


@pytest.fixture(scope="module")
def example_both(tmp_path_factory):
    """The example protocol for one participant: a dry run's session and the fast path's."""
    ensure_example_installed()
    sessions = tmp_path_factory.mktemp("fm") / "sessions"
    assert main(["dry-run", str(PROTOCOL), "--participant", "P01", "--seed", "1",
                 "--sessions", str(sessions), "--quiet"]) == 0
    (journal,) = sessions.glob("P01/*/journal.jsonl")
    full = [json.loads(line) for line in journal.read_text().splitlines()]
    fast = FastSession(load_protocol(PROTOCOL), population.draw("P01", 1), order_seed=1).run()
    return full, fast, sessions


def _ended(journal: list[dict]) -> dict[int, dict]:
    return {e["trial"]: e for e in journal if e["event"] == "trial_ended"}


def test_the_plugin_kind_ends_its_trials_on_the_fast_path_as_in_a_dry_run(example_both):
    full, fast, _ = example_both
    dry, quick = _ended(full), _ended(fast.session.journal)
    assert sorted(dry) == sorted(quick) == list(range(1, 8))
    assert abs(dry[1]["q0"] - quick[1]["q0"]) <= 5  # the auto q0 search, by its own handler
    for i in (2, 3):  # force_matching: its handler's targets, in its order, timed alike
        assert quick[i]["targets"] == dry[i]["targets"]
        assert quick[i]["settle_s"] == dry[i]["settle_s"]
    for i in range(4, 8):  # the user study, C1 against the plug-in's lead_then_follow
        assert quick[i]["ended_by"] == dry[i]["ended_by"] == "operator"
        assert abs(quick[i]["handshakes"] - dry[i]["handshakes"]) <= 1
    fm = [t for t in fast.trials if t.kind == "force_matching"]
    assert len(fm) == 2 and {"target_n", "error_n", "matched"} <= set(fm[0].columns)


def test_both_paths_count_handshakes_with_the_one_counter(example_both):
    _, fast, sessions = example_both
    full = [t for t in dataset.load([sessions]).trials if t.kind == "user_study"]
    (journal,) = sessions.glob("P01/*/journal.jsonl")
    dry = _ended([json.loads(line) for line in journal.read_text().splitlines()])
    quick = _ended(fast.session.journal)
    fast_trials = [t for t in fast.trials if t.kind == "user_study"]
    assert len(full) == len(fast_trials) == 4
    for trials, counts in ((full, dry), (fast_trials, quick)):
        for trial in trials:
            assert trial.t is not None
            counter = api.HandshakeCounter()  # the same contact trace, replayed
            for t, contact in zip(trial.t, trial.contact, strict=True):
                counter.update(float(t), bool(contact))
            assert counter.count == counts[trial.index]["handshakes"] > 0


def test_a_flicker_shorter_than_the_gap_is_one_handshake():
    # contact, a 50 ms drop (one sensor at its threshold), contact, then a real release
    trace = [(k * 0.01, 0.0 <= k * 0.01 < 1.0 or 1.05 <= k * 0.01 < 2.0 or 3.0 <= k * 0.01 < 3.5)
             for k in range(400)]
    counter = api.HandshakeCounter()
    for t, contact in trace:
        counter.update(t, contact)
    losses = sum(1 for (_, a), (_, b) in zip(trace, trace[1:], strict=False) if a and not b)
    assert counter.count == 2 and losses == 3  # counting every loss would make it three


def test_study_power_runs_the_example_with_its_plugin_controller(example_both, capsys):
    assert main(["study", "power", str(PROTOCOL), "--participants", "4", "--studies", "2",
                 "-j", "1", "--effect", "F_h:C1-LF", "--effect", "Q1:C1-LF", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert {r["effect"] for r in rows} == {"F_h:C1-LF", "Q1:C1-LF"}
    assert all(r["studies"] == 2 for r in rows)


# A kind the core has never seen, in a package of its own: a study whose trials end after a
# fixed number of handshakes (the API's counter); it declares the study roles and nothing else.
PACED = """
from dataclasses import dataclass
from typing import Annotated

from orchestrator import api


@dataclass(frozen=True, slots=True, kw_only=True)
class PacedSpec(api.PhaseSpec):
    controllers: Annotated[tuple[str, ...], api.Param("compared", controller=True,
                                                      min_items=1)] = ("C2", "C3")
    repetitions: Annotated[int, api.Param("times each", minimum=1)] = 2
    handshakes: Annotated[int, api.Param("handshakes per trial", minimum=1)] = 3
    questions: Annotated[tuple[api.Question, ...], api.Param(min_items=1)] = tuple(
        api.Question(**q) for q in api.THESIS_QUESTIONS)
    scale: Annotated[int, api.Param("answers 1..scale", minimum=2)] = 7
    kind: str = "paced_study"


class PacedTrial(api.TrialHandler[PacedSpec]):
    def __init__(self, ctx, plan, spec):
        super().__init__(ctx, plan, spec)
        self.handshakes = api.HandshakeCounter()

    def start(self, t):
        self.t_start = t
        name = str(self.plan.controller)
        return api.ControllerMode(self.ctx.controller(name), self.ctx.force_map,
                                  self.ctx.q0_for(name), f_limit_n=80.0)

    def on_tick(self, rec):
        self.handshakes.update(rec.inputs.t, rec.inputs.contact)
        if self.handshakes.count >= self.spec.handshakes and not self.handshakes.in_handshake:
            self.outcome.details.update(handshakes=self.handshakes.count, ended_by="paced")
            return "finish"
        return None


class PacedKind(api.PhaseKind[PacedSpec, PacedTrial]):
    name = "paced_study"
    spec = PacedSpec
    handler = PacedTrial
    roles = api.Roles(q0="needs", questionnaire=True, conditions=True, analysis="handshakes",
                      behaviour="handshakes")

    def plans(self, spec, ctx):
        order = ctx.controller_order or [c for c in spec.controllers
                                         for _ in range(spec.repetitions)]
        return [api.PlanDraft(controller=str(c)) for c in order]


KIND = PacedKind()
"""
FAST_RUN = """
import json, sys
from orchestrator.simulation.fastsim import FastSession
from orchestrator.protocol import load_protocol
from orchestrator.simulation import population
run = FastSession(load_protocol(sys.argv[1]), population.draw("P02", 3)).run()
print(json.dumps({"journal": run.session.journal, "responses": len(run.responses),
                  "kinds": sorted({t.kind for t in run.trials})}))
"""


@pytest.fixture
def paced(tmp_path):
    root = make_dist(tmp_path / "site", "paced-lab",
                     {"handshake.phases": {"paced_study": "paced_lab:KIND"}},
                     {"paced_lab.py": PACED, "fast_run.py": FAST_RUN})
    path = tmp_path / "paced.yaml"
    path.write_text("name: paced\ncontrollers: {C2: {preset: C2}, C3: {preset: C3}}\n"
                    "phases:\n  - kind: calibrate_q0\n    mode: auto\n"
                    "  - kind: paced_study\n    handshakes: 3\n")
    return root, path


def test_a_plugin_study_kind_gets_the_fast_path_and_study_power(paced):
    root, path = paced
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), os.environ.get("PYTHONPATH",
                                                                                  "")]))
    proc = subprocess.run([sys.executable, str(root / "fast_run.py"), str(path)], env=env,
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    run = json.loads(proc.stdout)
    ended = [e for e in run["journal"] if e["event"] == "trial_ended" and e["trial"] > 1]
    assert len(ended) == 4 and all(e["ended_by"] == "paced" and e["handshakes"] == 3
                                   for e in ended)  # its own handler ended each trial
    assert run["responses"] == 4 and run["kinds"] == ["paced_study"]
    power = handshake(["study", "power", str(path), "--participants", "4", "--studies", "2",
                       "-j", "1", "--effect", "F_h:C2-C3", "--effect", "Q5:C2-C3", "--json"],
                      pythonpath=root)
    assert power.returncode == 0, power.stderr
    rows = json.loads(power.stdout)["rows"]
    assert {r["effect"] for r in rows} == {"F_h:C2-C3", "Q5:C2-C3"}
