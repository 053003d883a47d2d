"""The ranges of whole-number options a command checks (its argparse type, in
orchestrator/commands/options.py, makes an out-of-range value a one-line error, exit 2)."""

from __future__ import annotations

MAX_PARTICIPANTS = 999  # a study's ids are zero-padded to three digits at most
MAX_JOBS = 64  # worker processes: far beyond any rig PC's cores, short of a fork bomb
