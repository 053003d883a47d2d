"""The LSL publisher: a child process that owns the pylsl outlets, so that pylsl's
conversions and liblsl's pushes never take the control loop's interpreter lock.

The loop's process writes each recorded row and each journal line into two shared-memory
rings (orchestrator/lab/ring.py); this process drains them every ``POLL_S`` and pushes chunks.
It reports back through a small shared status table: per stream whether the outlet opened,
how many samples went out, whether it has consumers, and the error that stopped it. It can
never hold the loop up: the loop only writes to the rings and reads the table, and goes on
whether this process is alive or not. It ends when told to (after pushing what is left),
or on its own when the loop's process is gone.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing import shared_memory
from typing import Any

import numpy as np

from orchestrator.lab.ring import Ring

POLL_S = 0.05  # how often the rings are drained (a marker reaches the network within it):
# each wake-up (and liblsl's sends after it) is a moment the loop may find the CPUs busy
CONSUMERS_EVERY = 2  # wakes between two looks at whether the outlets have consumers
LINGER_S = 0.5  # after the last push, before the outlets close: lets inlets take the tail
NICE = 5  # below the loop's process: on a busy machine the loop gets the processor first
KINDS = ("sensors", "hand", "markers", "publisher")  # rows of the status table
OPENING, OPEN, NOT_OPENED, STOPPED = 0, 1, 2, 3  # a row's state
STATUS = np.dtype([("state", "u1"), ("consumers", "u1"), ("pushed", "<i8"), ("error", "S240")])
STOP, READY, DONE = 0, 1, 2  # flags at the head of the status block

# One tick's record: the row's values as the loop wrote them, all float64 so the ring is one
# struct format. ``t_sample`` is the sensor sample's time on the host clock (the sensors
# stream's stamp); a record offered without it takes the tick's ``t``.
TICK = np.dtype([(n, "<f8") for n in ("t", "new", "FSR1", "FSR2", "FSR3", "F_h", "q_ref",
                                      "q_output", "current_mA", "t_sample")])
MARKER_TEXT = 1013  # bytes per record; a longer marker continues in the next records
MARKER = np.dtype([("t", "<f8"), ("more", "u1"), ("length", "<u2"),
                   ("text", f"S{MARKER_TEXT}")])


def tick_complete(values: tuple[Any, ...]) -> tuple[Any, ...]:
    """A tick offered without its sample time: the sample time is the tick's ``t``."""
    return (*values, values[0])


class Status:
    """The shared status table (made by the loop's side, written by the publisher)."""

    def __init__(self, name: str | None = None) -> None:
        size = 64 + len(KINDS) * STATUS.itemsize
        self.owner = name is None
        self.shm = shared_memory.SharedMemory(name=name, create=self.owner,
                                              size=size if self.owner else 0)
        self.flags: np.ndarray = np.ndarray((8,), np.int64, buffer=self.shm.buf)
        self.rows: np.ndarray = np.ndarray((len(KINDS),), STATUS, buffer=self.shm.buf, offset=64)
        if self.owner:
            self.flags[:] = 0
            self.rows[:] = 0

    def __reduce__(self) -> Any:
        return (Status, (self.shm.name,))

    def row(self, kind: str) -> Any:
        return self.rows[KINDS.index(kind)]

    def error(self, kind: str) -> str:
        return bytes(self.row(kind)["error"]).decode("utf-8", "replace")

    def set_error(self, kind: str, state: int, exc: BaseException) -> None:
        text = f"{type(exc).__name__}: {exc}".encode("utf-8", "replace")[:STATUS["error"].itemsize]
        row = self.row(kind)
        row["error"] = text
        row["state"] = state

    def close(self) -> None:
        del self.flags, self.rows
        self.shm.close()
        if self.owner:
            self.shm.unlink()


@dataclass(frozen=True)
class Plan:
    """What the publisher needs to open the outlets: per stream (kind, name, type, channels,
    nominal rate, channel format, source id, metadata), and the LSL time offset."""

    streams: tuple[tuple[str, str, str, tuple[tuple[str, str, str], ...], float, int, str,
                         dict[str, str]], ...]
    offset: float
    parent: int
    outlet_factory: Callable[[Any], Any] | None = None


def serve(plan: Plan, ticks: Ring, markers: Ring, status: Status) -> None:
    """The publisher process's whole life: open, drain and push until told to stop, close."""
    _detach_from_the_terminal()
    import pylsl

    make = plan.outlet_factory or pylsl.StreamOutlet
    outlets: dict[str, Any] = {}
    for kind, name, type_, channels, rate, fmt, source_id, meta in plan.streams:
        try:
            outlets[kind] = make(stream_info(pylsl, name, type_, channels, rate, fmt,
                                             source_id, meta))
            status.row(kind)["state"] = OPEN
        except Exception as exc:  # noqa: BLE001 - liblsl or the network: report, go on
            status.set_error(kind, NOT_OPENED, exc)
    status.flags[READY] = 1
    pusher = _Pusher(outlets, status, plan.offset)
    wakes = 0
    while True:
        stopping = bool(status.flags[STOP]) or os.getppid() != plan.parent
        try:
            if ticks.pending or markers.pending:
                pusher.push(ticks.take(), markers.take())
        except Exception as exc:  # noqa: BLE001 - say why, never die silently
            status.set_error("publisher", STOPPED, exc)
            break
        if wakes % CONSUMERS_EVERY == 0 or stopping:
            pusher.note_consumers()
        wakes += 1
        if stopping and not ticks.pending and not markers.pending:
            break
        time.sleep(POLL_S)
    if any(status.rows["consumers"]) and os.getppid() == plan.parent:
        time.sleep(LINGER_S)
    outlets.clear()  # liblsl closes an outlet when its last reference goes
    status.flags[DONE] = 1
    for block in (ticks, markers, status):
        block.close()  # this side only lets go; the loop's side removes the blocks


class _Pusher:
    def __init__(self, outlets: dict[str, Any], status: Status, offset: float) -> None:
        self.outlets = outlets
        self.status = status
        self.offset = offset
        self._parts: list[bytes] = []  # a marker's text so far, while it continues

    def push(self, ticks: np.ndarray, markers: np.ndarray) -> None:
        if len(ticks):
            hand = np.column_stack([ticks[f] for f in ("q_ref", "q_output", "current_mA")])
            self._push("hand", hand.astype(np.int32), (ticks["t"] + self.offset).tolist())
            new = ticks[ticks["new"] != 0]
            if len(new):
                sensors = np.column_stack([new[f] for f in ("FSR1", "FSR2", "FSR3", "F_h")])
                self._push("sensors", sensors.astype(np.float32),
                           (new["t_sample"] + self.offset).tolist())
        for rec in markers:
            self._parts.append(bytes(rec["text"])[:int(rec["length"])])
            if not rec["more"]:
                text = b"".join(self._parts).decode("utf-8", "replace")
                self._parts = []
                self._push("markers", [text], float(rec["t"]) + self.offset)

    def _push(self, kind: str, data: Any, stamps: Any) -> None:
        row = self.status.row(kind)
        if kind not in self.outlets or row["state"] != OPEN:
            return
        try:
            if kind == "markers":
                self.outlets[kind].push_sample(data, stamps)
                row["pushed"] += 1
            else:
                self.outlets[kind].push_chunk(data, stamps)
                row["pushed"] += len(data)
        except Exception as exc:  # noqa: BLE001 - report once, the other streams go on
            self.status.set_error(kind, STOPPED, exc)

    def note_consumers(self) -> None:
        for kind, outlet in self.outlets.items():
            try:
                self.status.row(kind)["consumers"] = bool(outlet.have_consumers())
            except Exception:  # noqa: BLE001 - a broken outlet has no consumers
                self.status.row(kind)["consumers"] = 0


def stream_info(pylsl: Any, name: str, type_: str, channels: tuple[tuple[str, str, str], ...],
                rate: float, fmt: int, source_id: str, meta: dict[str, str]) -> Any:
    """A StreamInfo with the XDF ``desc``: channels (label, unit, type), device, session."""
    info = pylsl.StreamInfo(name, type_, len(channels), rate, fmt, source_id)
    desc = info.desc()
    chans = desc.append_child("channels")
    for label, unit, ctype in channels:
        ch = chans.append_child("channel")
        ch.append_child_value("label", label)
        ch.append_child_value("unit", unit)
        ch.append_child_value("type", ctype)
    acq = desc.append_child("acquisition")
    acq.append_child_value("manufacturer", "handshake")
    acq.append_child_value("model", meta["device"])
    for key in ("participant", "session_id", "software_version", "protocol", "mode",
                "hand", "sensors", "clock"):
        desc.append_child_value(key, meta.get(key, ""))
    return info


def _detach_from_the_terminal() -> None:
    """The operator's keys and the run's signal handling are the loop process's: here Ctrl-C,
    Ctrl-Z and a lost terminal do nothing, a handler inherited from it is undone, and the
    process runs below the loop's priority."""
    for sig in signal.valid_signals():
        try:
            if callable(signal.getsignal(sig)):
                signal.signal(sig, signal.SIG_DFL)
        except (OSError, ValueError):
            pass
    for name in ("SIGINT", "SIGTSTP", "SIGHUP", "SIGQUIT", "SIGTTOU", "SIGTTIN"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)
    try:  # SCHED_BATCH: a publisher waking never preempts the loop, which does preempt it
        os.sched_setscheduler(0, getattr(os, "SCHED_BATCH", os.SCHED_OTHER), os.sched_param(0))
    except (AttributeError, OSError):
        pass
    try:
        os.nice(NICE)
    except (AttributeError, OSError):
        pass
