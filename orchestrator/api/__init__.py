"""The public API of handshake: what plug-ins and scripts import (docs/plugins.md,
docs/scripting.md). Names not listed in ``__all__`` are internal and may change."""

from __future__ import annotations

from orchestrator.api.scripting import (
    Analysis,
    RunResult,
    ScriptError,
    analyse,
    dry_run,
    shipped_protocols,
)

__all__ = ["Analysis", "RunResult", "ScriptError", "analyse", "dry_run", "shipped_protocols"]
