"""The rig as data: a rig profile (``rigs/sim.yaml``, docs/rig.md) names the rig's devices,
its calibration (each fit with its source) and safety bounds that may only tighten a
protocol's. ``layers`` merges protocol < rig < participant < command line and records where
each effective value came from; ``locate`` finds the profile a command uses."""

from __future__ import annotations

from orchestrator.rigfile.profile import Device, RigError, RigProfile, load_rig, parse_rig
from orchestrator.rigfile.schema import rig_schema

__all__ = ["Device", "RigError", "RigProfile", "load_rig", "parse_rig", "rig_schema"]
