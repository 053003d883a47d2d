"""The trial handler's former home: it lives in the public API now
(orchestrator/api/handler.py); these names stay importable from here."""

from orchestrator.api.handler import HandshakeCounter, TrialHandler, TrialOutcome

__all__ = ["HandshakeCounter", "TrialHandler", "TrialOutcome"]
