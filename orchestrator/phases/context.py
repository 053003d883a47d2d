"""The run context's former home: it lives in the public API now (orchestrator/api/context.py);
the name stays importable from here."""

from orchestrator.api.context import RunContext

__all__ = ["RunContext"]
