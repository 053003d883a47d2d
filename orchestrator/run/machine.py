"""The hierarchical state machine of a run, built from the frozen schedule.

Phases are compound states, trials are compound states inside them, and each trial walks
``ready -> running [-> questions] -> (next trial)``; ``running -> suspended -> ready`` redoes a
trial after the operator confirms. ``emergency`` is reachable from every state and leads to the
final ``aborted``; the end of the last trial leads to the final ``completed``.

The machine only decides; it does no I/O. Its own callbacks tell whoever runs it (the
``listener`` of the ``RunModel``) what happened: ``before_change`` / ``after_change`` around every
change, ``trial_entered(index)`` when a trial's state is entered, ``entered(sub)`` for each of a
trial's sub-states (the states' ``on_enter``), ``trial_left(completed)`` on ``finish`` and
``suspend``, ``run_stopped(final)`` in ``emergency`` and the final states; its guards
(``conditions``) ask the listener whether a trial may start (``sensor_present``, ``not_paused``).
So nobody parses a state's name to learn where the run is. Built with ``transitions``:
``queued=True``, ``auto_transitions=False``, ``.`` as the separator, no thread-based timeouts
(timeouts are driven from the loop's clock).
"""

from __future__ import annotations

import copy
import functools
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal, Protocol

from transitions.extensions import HierarchicalMachine
from transitions.extensions.nesting import NestedState

SEP = "."
SETUP = "setup"
EMERGENCY = "emergency"
ABORTED = "aborted"
COMPLETED = "completed"
FINAL_STATES = frozenset({ABORTED, COMPLETED})


class _State(NestedState):
    separator = SEP


class _Machine(HierarchicalMachine):
    state_cls = _State


@dataclass(frozen=True, slots=True)
class TrialNode:
    """Where a trial sits in the machine."""

    index: int  # 1-based over the whole protocol
    phase: str
    kind: str
    questions: bool  # a questionnaire follows the trial (user study)

    @property
    def state(self) -> str:
        return f"{self.phase}{SEP}t{self.index:02d}"


def trial_nodes(schedule: Sequence[Any], kind_of: Callable[[str], Any]) -> list[TrialNode]:
    """One node per planned trial (objects with ``index``, ``phase_name`` and ``kind``);
    ``kind_of(phase_name)`` is the phase's kind as the protocol resolved it
    (``Protocol.kind_of``)."""
    return [
        TrialNode(int(p.index), str(p.phase_name), str(p.kind),
                  bool(kind_of(str(p.phase_name)).questionnaire))
        for p in schedule
    ]


def machine_definition(nodes: Sequence[TrialNode], model: RunModel | None = None,
                       ) -> tuple[list[dict], list[dict]]:
    """States and transitions (the ``transitions`` library's dict form) for these trials;
    with ``model``, each state and transition carries its callbacks and guards."""
    def sub(name: str) -> str | dict:
        return {"name": name, "on_enter": f"_enter_{name}"} if model is not None else name

    phases: dict[str, list[dict]] = {}
    for node in nodes:
        children = [sub("ready"), sub("running"), sub("suspended")]
        if node.questions:
            children.insert(2, sub("questions"))
        trial: dict[str, Any] = {"name": f"t{node.index:02d}", "children": children,
                                 "initial": "ready"}
        if model is not None:
            trial["on_enter"] = functools.partial(model._enter_trial, node.index)
        phases.setdefault(node.phase, []).append(trial)
    halts = {"on_enter": "_enter_emergency"} if model is not None else {}
    ends = {"on_enter": "_enter_final"} if model is not None else {}
    states: list[dict] = [{"name": SETUP}]
    for phase, trials in phases.items():
        states.append({"name": phase, "children": trials, "initial": trials[0]["name"]})
    states += [{"name": EMERGENCY, **halts}, {"name": ABORTED, "final": True, **ends},
               {"name": COMPLETED, "final": True, **ends}]
    hooked = model is not None

    transitions: list[dict] = []
    first = f"{nodes[0].state}{SEP}ready" if nodes else COMPLETED
    transitions.append({"trigger": "go", "source": SETUP, "dest": first})
    for k, node in enumerate(nodes):
        nxt = f"{nodes[k + 1].state}{SEP}ready" if k + 1 < len(nodes) else COMPLETED
        s = node.state
        begin_if = {"conditions": ["_sensor_present", "_not_paused"]} if hooked else {}
        retry_if = {"conditions": ["_sensor_present"]} if hooked else {}
        done = {"before": "_trial_done"} if hooked else {}
        cut = {"before": "_trial_cut"} if hooked else {}
        transitions.append({"trigger": "begin", "source": f"{s}{SEP}ready",
                            "dest": f"{s}{SEP}running", **begin_if})
        transitions.append({"trigger": "finish", "source": f"{s}{SEP}running",
                            "dest": f"{s}{SEP}questions" if node.questions else nxt, **done})
        if node.questions:
            transitions.append({"trigger": "answered", "source": f"{s}{SEP}questions",
                                "dest": nxt})
        transitions.append({"trigger": "suspend", "source": f"{s}{SEP}running",
                            "dest": f"{s}{SEP}suspended", **cut})
        transitions.append({"trigger": "retry", "source": f"{s}{SEP}suspended",
                            "dest": f"{s}{SEP}ready", **retry_if})
    live = [st["name"] for st in states if st["name"] not in FINAL_STATES]
    transitions.append({"trigger": "emergency", "source": live, "dest": EMERGENCY})
    transitions.append({"trigger": "halt", "source": EMERGENCY, "dest": ABORTED})
    return states, transitions


class RunListener(Protocol):
    """What a ``RunModel``'s listener hears (the orchestrator; a missing method is a no-op, a
    missing guard allows)."""

    def before_change(self, source: str, dest: str, trigger: str) -> None: ...
    def trial_left(self, completed: bool) -> None: ...
    def trial_entered(self, index: int) -> None: ...
    def entered(self, sub: str) -> None: ...
    def run_stopped(self, final: bool) -> None: ...
    def after_change(self, source: str, dest: str, trigger: str) -> None: ...
    def sensor_present(self) -> bool: ...
    def not_paused(self) -> bool: ...


class RunModel:
    """The model the machine drives: ``on_change(old, new, event)`` hears every change, and
    ``listener`` (a ``RunListener``) the machine's callbacks and guards."""

    state: str

    def __init__(self, on_change: Callable[[str, str, str], None] | None = None,
                 listener: Any = None) -> None:
        self._on_change = on_change
        self._listener = listener

    def _hear(self, name: str, *args: Any) -> Any:
        hook = getattr(self._listener, name, None)
        return hook(*args) if hook is not None else None

    def _before(self, event: Any) -> None:
        t = event.transition
        self._hear("before_change", t.source, t.dest, event.event.name)

    def _changed(self, event: Any) -> None:
        t = event.transition
        if self._on_change is not None:
            self._on_change(t.source, t.dest, event.event.name)
        self._hear("after_change", t.source, t.dest, event.event.name)

    def _trial_done(self, event: Any) -> None:
        self._hear("trial_left", True)

    def _trial_cut(self, event: Any) -> None:
        self._hear("trial_left", False)

    def _enter_trial(self, index: int, event: Any) -> None:
        self._hear("trial_entered", index)

    def _enter_ready(self, event: Any) -> None:
        self._hear("entered", "ready")

    def _enter_running(self, event: Any) -> None:
        self._hear("entered", "running")

    def _enter_questions(self, event: Any) -> None:
        self._hear("entered", "questions")

    def _enter_suspended(self, event: Any) -> None:
        self._hear("entered", "suspended")

    def _enter_emergency(self, event: Any) -> None:
        self._hear("run_stopped", False)

    def _enter_final(self, event: Any) -> None:
        self._hear("run_stopped", True)

    def _sensor_present(self, event: Any) -> bool:
        return self._hear("sensor_present") is not False

    def _not_paused(self, event: Any) -> bool:
        return self._hear("not_paused") is not False


def build_machine(
    schedule: Sequence[Any],
    model: RunModel,
    kind_of: Callable[[str], Any],
    initial: str = SETUP,
) -> HierarchicalMachine:
    """The run's machine over ``model``; ``initial`` may be a trial's ``ready`` (resume)."""
    states, transitions = machine_definition(trial_nodes(schedule, kind_of), model)
    return _Machine(model=model, states=states, transitions=transitions, initial=initial,
                    auto_transitions=False, queued=True, send_event=True,
                    before_state_change="_before", after_state_change="_changed",
                    model_attribute="state")


def diagram(schedule: Sequence[Any], kind_of: Callable[[str], Any], title: str,
            fmt: str = "mermaid") -> str:
    """The machine as Mermaid or Graphviz dot source (``transitions``' own diagram support)."""
    from transitions.extensions import HierarchicalGraphMachine

    graph_state = HierarchicalGraphMachine.state_cls

    class _GState(graph_state):  # type: ignore[misc, valid-type]
        separator = SEP

    class _GMachine(HierarchicalGraphMachine):
        state_cls = _GState
        # top to bottom: the trials of a phase stack instead of forming one row thousands of
        # pixels wide; and no state is drawn as active — a diagram shows no run in progress
        machine_attributes = {**HierarchicalGraphMachine.machine_attributes, "rankdir": "TB"}
        style_attributes: dict[str, Any] = copy.deepcopy(
            HierarchicalGraphMachine.style_attributes)  # type: ignore[arg-type]
        style_attributes["node"]["active"] = dict(style_attributes["node"]["inactive"])
        style_attributes["graph"]["active"] = dict(style_attributes["graph"]["default"])

    states, transitions = machine_definition(trial_nodes(schedule, kind_of))
    engine: Literal["graphviz", "mermaid"] = "mermaid" if fmt == "mermaid" else "graphviz"
    if engine == "graphviz":
        states, transitions = _flat_trials(states, transitions)
    m = _GMachine(states=states, transitions=transitions, initial=SETUP,
                  auto_transitions=False, title=title, graph_engine=engine,
                  show_state_attributes=False)
    graph = m.get_graph()
    return graph.draw(None) if engine == "mermaid" else _one_emergency_label(graph.source)


_INTO_EMERGENCY = re.compile(rf"^(\s*\S+ -> {EMERGENCY} \[)(?:head)?label={EMERGENCY}\s*")


def _one_emergency_label(source: str) -> str:
    """Every state has an ``emergency`` edge: drawn with a label each, the labels pile up on
    one another at the emergency node. Drawn dashed and unlabelled instead, with the node
    saying once what the dashed edges are."""
    lines = []
    for line in source.splitlines():
        line = _INTO_EMERGENCY.sub(r'\1style=dashed color=gray45 ', line)
        if line.lstrip().startswith(f"{EMERGENCY} [label="):
            line = line.replace(f'label="{EMERGENCY}\\l"',
                                f'label="{EMERGENCY}\\l(x, from every state:\\ldashed edges)\\l"')
        lines.append(line)
    return "\n".join(lines) + ("\n" if source.endswith("\n") else "")


_TRIAL_SUB = re.compile(rf"^(.+){re.escape(SEP)}(t\d+){re.escape(SEP)}(\w+)$")


def _flat_trials(states: list[dict], transitions: list[dict]) -> tuple[list[dict], list[dict]]:
    """The same machine with each trial's sub-states drawn as ``tNN-sub`` inside its phase:
    Graphviz then stacks a phase's trials in one column instead of a staircase of clusters
    (a 15-trial study was 8000 points wide)."""
    flat: list[dict] = []
    for st in states:
        trials = st.get("children")
        if not trials:
            flat.append(st)
            continue
        children = [f"{t['name']}-{sub}" for t in trials for sub in t["children"]]
        flat.append({"name": st["name"], "children": children, "initial": children[0]})

    def rename(x: Any) -> Any:
        if isinstance(x, list):
            return [rename(v) for v in x]
        return _TRIAL_SUB.sub(rf"\1{SEP}\2-\3", x)

    return flat, [{**t, "source": rename(t["source"]), "dest": rename(t["dest"])}
                  for t in transitions]
