"""Checklist items that follow the protocol's phases: when the protocol calibrates q0 itself,
"calibration is loaded (q0 ...)" cannot be true before the run, so it is asked after the
calibrate_q0 phase, at the first ``ready`` with a q0, before that trial can start.

It works around the orchestrator without changing it: as an agent it watches the states, as
the operator input it takes the first Enter/``c`` at that ``ready`` as the confirmation (the
trial does not start on it), and as the snapshot box it puts the question on the panel (a
prompt, so the key reader maps Enter to confirm). ``x`` stops as everywhere.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from orchestrator.operator.checklist import Checklist, ChecklistItem
from orchestrator.operator.inputs import OperatorEvent, OperatorInput
from orchestrator.operator.snapshot import Snapshot, SnapshotBox

CALIBRATION_AFTER_Q0 = ChecklistItem(
    "calibration", "Calibration is loaded (q0 from the calibrate_q0 phase, and the FSR cubic "
    "for this rig)")


class LateChecklist:
    """The items asked after their phase; ``checklist`` is set once the pre-run part passed."""

    def __init__(self, session: Any, item: ChecklistItem = CALIBRATION_AFTER_Q0) -> None:
        self.session = session
        self.item = item
        self.checklist: Checklist | None = None
        self.armed = False  # the question is on the panel now
        self.q0: int | None = None

    @property
    def pending(self) -> bool:
        """Not confirmed yet (and the pre-run part passed)."""
        return self.checklist is not None and self.item.id in {
            i.id for i in self.checklist.pending}

    # agent hooks (orchestrator.run.orchestrator calls them in the loop thread)
    def on_state(self, orch: Any, sub: str, plan: Any) -> None:
        self.q0 = orch.q0
        self.armed = bool(self.pending and sub == "ready" and orch.q0 is not None
                          and orch.protocol.kind_of(plan.phase_name).roles.q0 != "provides")

    def on_tick(self, orch: Any, rec: Any) -> None:
        return None

    def confirm(self, event: OperatorEvent) -> None:
        """The operator confirmed the item: store it with its time, like the pre-run ones."""
        assert self.checklist is not None
        self.checklist.confirm(self.item.id)
        self.armed = False
        self.session.journal("operator", "checklist_confirmed", item=self.item.id, q0=self.q0,
                             after="q0 calibration")
        self.session.update_manifest(checklist=self.checklist.as_manifest())

    def question(self) -> str:
        return f"Checklist: {self.item.text.replace('q0 from', f'q0 = {self.q0} from')}?"


class GatedInput(OperatorInput):
    """Operator input whose first Enter/``c`` at the armed ``ready`` confirms the late item."""

    def __init__(self, late: LateChecklist) -> None:
        super().__init__()
        self.late = late

    def drain(self) -> list[OperatorEvent]:
        events = super().drain()
        if not events or not self.late.armed:
            return events
        kept = []
        for event in events:
            if self.late.armed and event.kind in ("start", "confirm"):
                self.late.confirm(event)
            else:
                kept.append(event)
        return kept


class GatedBox(SnapshotBox):
    """The panel's mailbox, with the late question shown while it is armed."""

    def __init__(self, late: LateChecklist) -> None:
        self.late = late
        self._value = Snapshot()

    @property
    def value(self) -> Snapshot:  # type: ignore[override]
        return self._value

    @value.setter
    def value(self, snap: Snapshot) -> None:
        if self.late.armed and snap.status == "running":
            snap = replace(snap, prompt=self.late.question(),
                           keys=(("x", "EMERGENCY STOP (opens the hand)"),
                                 ("Enter / c", "yes, confirmed"), ("o", "operator note")))
        self._value = snap


class Agents:
    """Two agents in one (the late checklist beside a dry run's own agent)."""

    def __init__(self, *agents: Any) -> None:
        self.agents = [a for a in agents if a is not None]

    def on_state(self, orch: Any, sub: str, plan: Any) -> None:
        for a in self.agents:
            a.on_state(orch, sub, plan)

    def on_tick(self, orch: Any, rec: Any) -> None:
        for a in self.agents:
            a.on_tick(orch, rec)
