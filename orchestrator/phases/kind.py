"""The kind interface's former home: it lives in the public API now (orchestrator/api/kind.py);
these names stay importable from here for kinds written against this path."""

from orchestrator.api.kind import (
    API_VERSION,
    CheckContext,
    PhaseCheck,
    PhaseKind,
    PlanContext,
    PlanDraft,
    ReportSection,
)
from orchestrator.api.roles import AnalysisRole, Behaviour, Roles

__all__ = ["API_VERSION", "AnalysisRole", "Behaviour", "CheckContext", "PhaseCheck",
           "PhaseKind", "PlanContext", "PlanDraft", "ReportSection", "Roles"]
