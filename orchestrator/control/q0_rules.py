"""The q0 rules every run context keeps alike: the orchestrator's (a run) and the fast path's
(``simulation/fastctx.py``). Each class gives ``q0``, ``controller(name)`` and ``fail``; how q0
is then kept (the session, the participant's store) is each one's own."""

from __future__ import annotations

from orchestrator.control.controllers import ControllerLaw

NO_Q0 = "no q0 for this participant: run a calibrate_q0 phase first"


class Q0Rules:
    """``require_q0`` and ``q0_for`` (``orchestrator.api.RunContext``) on top of the class's
    ``q0``, ``controller`` and ``fail``."""

    q0: int | None

    def controller(self, name: str) -> ControllerLaw:
        raise NotImplementedError

    def fail(self, reason: str) -> None:
        raise NotImplementedError

    def require_q0(self) -> int:
        """The participant's q0; a clear failure when there is none."""
        if self.q0 is None:
            self.fail(NO_Q0)
            return 0
        return self.q0

    def q0_for(self, controller: str) -> int:
        """q0 for a controller (P does not use it)."""
        if not getattr(self.controller(controller), "uses_q0", True):
            return self.q0 or 0
        return self.require_q0()
