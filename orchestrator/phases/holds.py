"""Open-loop position holds shared by the step and pseudorandom trials (thesis 4.2, 4.3): the
handler is part of the public API (orchestrator/api/handler.py: HoldSequence), so a plug-in's
hold-based kind uses the same one."""

from orchestrator.api.handler import HoldSequence

__all__ = ["HoldSequence"]
