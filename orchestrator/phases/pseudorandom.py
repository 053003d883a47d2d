"""Pseudorandom trial (thesis 4.3): 44 distinct references in a seeded order, 3 s each.

The order comes from the frozen schedule (``orchestrator.schedule``), written into the session
before the first trial, and is the same for every participant.
"""

from orchestrator.phases.holds import HoldSequence


class PseudorandomTrial(HoldSequence):
    """One pseudorandom trial: ``plan.levels`` in the schedule's order."""
