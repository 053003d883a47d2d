"""``--load N`` for the benches: N CPU-hog processes (``while True: pass``, the busy rig PC of
docs/rig-pc.md) for the length of a measurement, always stopped afterwards.

    with cpu_load(2):
        ...  # measured under load

The hogs run SCHED_OTHER at nice 0 even when the bench itself is SCHED_FIFO (a child would
inherit the policy otherwise), and die with the bench, even if it is killed.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import os
import signal
import subprocess
import sys
from collections.abc import Iterator

PR_SET_PDEATHSIG = 1
HOG = "while True: pass"


def _hog_setup() -> None:
    """In the child before exec: normal priority, and SIGKILL when the bench dies."""
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def cpu_load(n: int) -> Iterator[list[subprocess.Popen]]:
    """Run ``n`` busy-loop processes for the length of the block."""
    procs: list[subprocess.Popen] = []
    try:
        for _ in range(max(0, n)):
            procs.append(subprocess.Popen([sys.executable, "-c", HOG], preexec_fn=_hog_setup,
                                          stdin=subprocess.DEVNULL))
        yield procs
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait()


def add_load_argument(parser: argparse.ArgumentParser) -> None:
    """The common ``--load N`` option."""
    parser.add_argument("--load", type=int, default=0, metavar="N",
                        help="run N CPU-hog processes during the measurement (default 0)")
