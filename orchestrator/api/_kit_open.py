"""The conformance kit's ``open_from_thread`` check (orchestrator.api.testing): while a loop
thread talks to the hand, ``open()`` called from another thread returns within 1 ms, whether
the device answers or has gone quiet (the loop then waits in a read), and the hand opens.

Every call is timed; the check holds the 90th percentile of each phase to the bound and
reports the worst call. A thread of a loaded host can be kept off the processor for
milliseconds whatever it calls; when the check fails it measures what the host costs a bare
10-byte pty write from another thread under the same contention, and says it, so a slow
device and a busy host can be told apart.
"""

from __future__ import annotations

import os
import select
import statistics
import sys
import threading
import time
import tty
from collections.abc import Callable

from orchestrator.api._kit_ports import Fail, OwnProcessEmulator, bounded
from orchestrator.api.devices import DeviceError, Hand

OPEN_BOUND_S = 0.001  # open() from another thread returns within this
OPEN_QUANTILE = 0.9  # ... for this share of the calls of each phase (the worst is reported)
CALLS = 100  # per phase
SPACING_S = 0.002
PHASE_BUDGET_S = 3.0  # a phase's calls stop after this long
# a run shortens the interpreter's switch interval to this (orchestrator.run.launch:
# short_gil_slices), so a waking thread is not queued 5 ms behind the loop; so does the check
RUN_GIL_SLICE_S = 0.0005


def open_from_thread(hand: Hand, emu: OwnProcessEmulator, figures: dict[str, float],
                     fail: Fail) -> None:
    """The check on ``hand``, connected and active on ``emu`` (its own-process emulator)."""
    lim = hand.limits
    slice_was = sys.getswitchinterval()
    sys.setswitchinterval(min(slice_was, RUN_GIL_SLICE_S))
    try:
        for phase in ("answering", "quiet"):
            if phase == "quiet":
                emu.pause()  # the loop now waits in read_state() for its timeout
            try:
                took = _while_looping(hand, lim.q_min + (lim.q_max - lim.q_min) // 3, fail)
            finally:
                emu.resume()
            _judge(phase, took, figures, fail)
    finally:
        sys.setswitchinterval(slice_was)
    _opens(hand, fail)


def _while_looping(hand: Hand, q: int, fail: Fail) -> list[float]:
    """CALLS open() calls from one thread while another sets references and reads."""
    stop = threading.Event()
    loop_error: list[BaseException] = []

    def loop() -> None:  # the control loop: a reference and a reading, over and over
        while not stop.is_set():
            try:
                hand.set_reference(q)
                hand.read_state()
            except DeviceError:  # a quiet device: the loop goes on, as the run's would
                continue
            except BaseException as exc:  # noqa: BLE001 - reported below
                loop_error.append(exc)
                return

    took: list[float] = []

    def emergency() -> None:  # neither the thread that connected nor the loop's
        time.sleep(0.02)  # the loop is under way
        end = time.monotonic() + PHASE_BUDGET_S  # an open() that queues: fewer calls, judged
        for _ in range(CALLS):
            if time.monotonic() > end:
                break
            t0 = time.perf_counter()
            hand.open()
            took.append(time.perf_counter() - t0)
            time.sleep(SPACING_S)

    looping = threading.Thread(target=loop, daemon=True, name="kit-loop")
    looping.start()
    try:
        out = bounded(emergency, 10.0)
    finally:
        stop.set()
        looping.join(timeout=2.0)
    if out.hung or out.error is not None:
        raise fail("open_from_thread", "open() from another thread "
                   f"{'hung (10 s)' if out.hung else f'raised {out.error!r}'}")
    if loop_error:
        raise fail("open_from_thread", "the loop's calls failed while open() was called from "
                   f"another thread: {loop_error[0]!r}")
    return took


def _judge(phase: str, took: list[float], figures: dict[str, float], fail: Fail) -> None:
    ranked = sorted(took)
    at = ranked[int(OPEN_QUANTILE * len(ranked)) - 1]
    worst, median = ranked[-1], statistics.median(ranked)
    figures.update({f"open_{phase}_p90_s": at, f"open_{phase}_max_s": worst,
                    f"open_{phase}_median_s": median})
    if at > OPEN_BOUND_S:
        host = _quantile(bare_write_latencies(), OPEN_QUANTILE)
        raise fail("open_from_thread", f"open() from another thread while the device is "
                   f"{phase}: {OPEN_QUANTILE:.0%} of {len(took)} calls within "
                   f"{at * 1e3:.2f} ms (median {median * 1e3:.3f} ms, worst "
                   f"{worst * 1e3:.2f} ms); allowed: {OPEN_BOUND_S * 1e3:g} ms. A bare pty "
                   f"write from another thread takes {host * 1e3:.2f} ms on this host now")


def _opens(hand: Hand, fail: Fail) -> None:
    """open() from another thread reaches the device: the hand opens."""
    lim = hand.limits
    hand.set_reference(lim.q_min + (lim.q_max - lim.q_min) // 3)
    time.sleep(0.3)
    closed = hand.read_state().q_output
    t = threading.Thread(target=hand.open, name="kit-open")
    t.start()
    t.join(timeout=1.0)
    time.sleep(0.3)
    opened = hand.read_state().q_output
    if opened > lim.q_min + (lim.q_max - lim.q_min) * 0.05:
        raise fail("open_from_thread", f"open() from another thread did not open the hand: "
                   f"q_output {closed} -> {opened} after 0.3 s (q_min {lim.q_min})")


def _quantile(values: list[float], q: float) -> float:
    ranked = sorted(values)
    return ranked[int(q * len(ranked)) - 1]


def bare_write_latencies(calls: int = CALLS) -> list[float]:
    """What the host costs the least any open() does: a 10-byte write to a pty from one thread
    while another runs Python, timed like the device's calls (the baseline)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    stop = threading.Event()

    def drain() -> None:
        while not stop.is_set():
            if select.select([master], [], [], 0.01)[0]:
                os.read(master, 4096)

    def busy() -> None:
        n = 0
        while not stop.is_set():
            n += sum(range(100))

    threads = [threading.Thread(target=f, daemon=True) for f in (drain, busy)]
    for t in threads:
        t.start()
    took: list[float] = []
    write: Callable[[], int] = lambda: os.write(slave, b"0123456789")  # noqa: E731
    try:
        for _ in range(calls):
            t0 = time.perf_counter()
            write()
            took.append(time.perf_counter() - t0)
            time.sleep(SPACING_S)
    finally:
        stop.set()
        for t in threads:
            t.join(timeout=1.0)
        os.close(master)
        os.close(slave)
    return took
