"""A hostile experiment kind for the tests: its handler misbehaves in one hook, chosen by the
phase's ``hook`` and ``does`` keys: it raises, returns what the hook may not, or never
returns. Installed as a plug-in (a ``handshake.phases`` entry point), so the orchestrator
meets it only the way it meets any package's kind."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.control.modes import ControlMode, HoldPosition
from orchestrator.phases.base import TrialHandler
from orchestrator.phases.kind import PhaseKind

HOOKS = ("start", "on_tick", "on_event", "operate", "status")
DOES = ("raises", "garbage", "spins", "blocks")


@dataclass(frozen=True, slots=True)
class HostileSpec:
    name: str
    hook: str
    does: str
    kind: str = "hostile_hold"


def _stuck_now() -> None:
    """Tell a waiting test the stall has begun (it then sends its signal)."""
    mark = os.environ.get("HOSTILE_MARK")
    if mark:
        Path(mark).write_text("stuck")


class HostileTrial(TrialHandler):
    """Holds the hand open for 1 s, misbehaving in ``spec.hook`` 0.1 s in."""

    def _misbehave(self) -> Any:
        if self.spec.does == "raises":
            raise ValueError("the kind's own bug")
        if self.spec.does == "garbage":
            return 42
        _stuck_now()
        if self.spec.does == "blocks":
            time.sleep(3600)
        while True:  # spins: pure Python that never returns
            pass

    def start(self, t: float) -> ControlMode:
        self.t_start = t
        if self.spec.hook == "start":
            return self._misbehave()  # type: ignore[no-any-return]
        return HoldPosition(0)

    def on_tick(self, rec: Any) -> str | None:
        elapsed = rec.inputs.t - self.t_start
        if self.spec.hook == "on_tick" and elapsed > 0.1:
            return self._misbehave()  # type: ignore[no-any-return]
        return "finish" if elapsed >= 1.0 else None

    def on_event(self, event: Any, t: float) -> str | None:
        return self._misbehave()  # type: ignore[no-any-return]

    def status(self) -> str:  # asked only for the panel, never by the trial's own logic
        if self.spec.hook == "status":
            return self._misbehave()  # type: ignore[no-any-return]
        return "holding"


class HostileKind(PhaseKind):
    name = "hostile_hold"
    title = "a kind whose handler misbehaves"
    spec = HostileSpec
    defaults = {"hook": "on_tick", "does": "raises"}
    handler = HostileTrial

    def properties(self) -> dict[str, Any]:
        return {"hook": {"enum": list(HOOKS), "default": "on_tick"},
                "does": {"enum": list(DOES), "default": "raises"}}

    def operate(self, op: Any, rec: Any) -> None:
        if rec.inputs.t - op.trial.t_start > 0.1:
            if op.trial.spec.hook == "operate":  # the kind's own dry-run code misbehaves
                op.trial._misbehave()
            op.send("jog", 1)  # reaches the handler's on_event


KIND = HostileKind()
