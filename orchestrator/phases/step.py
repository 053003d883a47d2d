"""Step trial (thesis 4.2): q_ref = 8000 for 3 s, then 15000 for 3 s, repeated per participant."""

from orchestrator.phases.holds import HoldSequence


class StepTrial(HoldSequence):
    """One step trial: the protocol's levels (default 8000, 15000) held ``hold_s`` each."""
