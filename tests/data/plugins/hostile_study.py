"""A hostile user-study kind for the tests of the fast path: the built-in user study, whose
handler (or ``operate``) misbehaves in one hook, chosen by the phase's ``hook`` and ``does``
keys: it raises, returns what the hook may not, or never returns. Installed as a plug-in (a
``handshake.phases`` entry point), so ``study power`` meets it as it meets any package's kind."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from orchestrator.api import Param
from orchestrator.phases.user_study import UserStudyKind, UserStudySpec, UserStudyTrial


@dataclass(frozen=True, slots=True, kw_only=True)
class HostileStudySpec(UserStudySpec):
    hook: Annotated[Literal["start", "on_tick", "on_event", "operate"],
                    Param("the hook that misbehaves")] = "on_tick"
    does: Annotated[Literal["raises", "garbage", "spins", "blocks"],
                    Param("what it does there")] = "raises"
    kind: str = "hostile_study"


def misbehave(does: str) -> Any:
    if does == "raises":
        raise ValueError("the kind's own bug")
    if does == "garbage":
        return 42
    mark = os.environ.get("HOSTILE_MARK")
    if mark:  # tell a waiting test the stall has begun
        Path(mark).write_text("stuck")
    if does == "blocks":
        time.sleep(3600)
    while True:  # spins: pure Python that never returns
        pass


class HostileStudyTrial(UserStudyTrial):
    def start(self, t: float) -> Any:
        mode = super().start(t)
        return misbehave(self.spec.does) if self.spec.hook == "start" else mode

    def on_tick(self, rec: Any) -> str | None:
        if self.spec.hook == "on_tick" and rec.inputs.t - self.t_start > 0.5:
            return misbehave(self.spec.does)  # type: ignore[no-any-return]
        return super().on_tick(rec)

    def on_event(self, event: Any, t: float) -> str | None:
        if self.spec.hook == "on_event":
            return misbehave(self.spec.does)  # type: ignore[no-any-return]
        return super().on_event(event, t)


class HostileStudyKind(UserStudyKind):
    name = "hostile_study"
    title = "a user study whose handler misbehaves"
    spec = HostileStudySpec
    handler = HostileStudyTrial

    def operate(self, op: Any, rec: Any) -> None:
        if op.trial.spec.hook == "operate" and rec.inputs.t - op.trial.t_start > 0.5:
            misbehave(op.trial.spec.does)
        super().operate(op, rec)


KIND = HostileStudyKind()
