"""A dry run's options, typed (``simulation.rig.SimRunOptions``): a module of its own, so the real
rig's commands, which import ``commands/options.py``, never import the simulation (an import
contract in pyproject.toml)."""

from __future__ import annotations

import argparse
from pathlib import Path

from orchestrator.simulation.rig import SimRunOptions


def sim_run_options(args: argparse.Namespace) -> SimRunOptions:
    """How a dry run is shown and driven, from its options."""
    sessions = getattr(args, "sessions", None)
    return SimRunOptions(realtime=bool(getattr(args, "realtime", False)),
                         operator=getattr(args, "operator", None),
                         quiet=bool(getattr(args, "quiet", False)),
                         sessions=Path(sessions) if sessions is not None else None,
                         realtime_plan=getattr(args, "realtime_plan", None))
