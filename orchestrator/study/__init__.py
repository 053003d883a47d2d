"""Whole studies: the roster and frozen counterbalanced orders (``design``, ``roster``), the
study lock, where each participant stands (``state``), running them (``sessions``, ``pool``)
and the study report with the order effect (``report``, ``order_effect``).
The command is ``orchestrator.commands.study``."""
