"""argparse types for whole numbers with a range, so an out-of-range value is argparse's
one-line error (exit 2) naming the option, before anything runs."""

from __future__ import annotations

import argparse
from collections.abc import Callable

MAX_PARTICIPANTS = 999  # a study's ids are zero-padded to three digits at most
MAX_JOBS = 64  # worker processes: far beyond any rig PC's cores, short of a fork bomb


def int_between(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse type: a whole number from ``lo`` to ``hi``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{value} is out of range; allowed: {lo} to {hi}")
        return value

    return parse

