"""A ring of fixed-size records in shared memory, for one writer and one reader in two
processes (the control loop and the LSL publisher, orchestrator/lab/lsl_publisher.py).

The record layout is a packed numpy dtype; the writer packs a record with ``struct`` (the
cheapest way to put a tuple of numbers into a buffer from Python), the reader takes all the
pending records as one numpy array. Two counters head the buffer: records written (moved only
by the writer) and records read (moved only by the reader). The writer never waits: when the
ring is full the record is dropped and counted. A record is complete before the written
count that covers it is stored, so the reader never sees half a record.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from multiprocessing import shared_memory
from typing import Any

import numpy as np

HEAD = 64  # bytes before the records: the two counters, then padding to a cache line
Complete = Callable[[tuple[Any, ...]], tuple[Any, ...]]


def struct_format(dtype: np.dtype) -> str:
    """The ``struct`` format that packs one record of a packed little-endian ``dtype``."""
    names = dtype.names or ()
    codes = []
    for name in names:
        f = dtype.fields[name][0]  # type: ignore[index]
        codes.append(f"{f.itemsize}s" if f.kind == "S" else f.char)
    fmt = "<" + "".join(codes)
    if struct.calcsize(fmt) != dtype.itemsize:
        raise ValueError(f"{dtype} is not packed: use a dtype without alignment padding")
    return fmt


class Ring:
    """``capacity`` records of ``dtype`` in a new shared-memory block (``name=None``) or in
    the block called ``name`` (the other process's side). ``complete`` fills in the trailing
    fields of a record offered short (a field added later that defaults to another)."""

    def __init__(self, dtype: Any, capacity: int, *, name: str | None = None,
                 complete: Complete | None = None) -> None:
        self.dtype = np.dtype(dtype)
        self.capacity = capacity
        self.width = len(self.dtype.names or ())
        size = HEAD + capacity * self.dtype.itemsize
        self.owner = name is None
        self.shm = shared_memory.SharedMemory(name=name, create=self.owner,
                                              size=size if self.owner else 0)
        buf: Any = self.shm.buf
        self._buf = buf
        self._count: Any = buf[:16].cast("Q")  # [written, read]
        if self.owner:
            self._count[0] = self._count[1] = 0
        self.records: np.ndarray = np.ndarray((capacity,), self.dtype, buffer=self._buf,
                                              offset=HEAD)
        self._pack = struct.Struct(struct_format(self.dtype)).pack_into
        self._size = self.dtype.itemsize
        self._complete = complete
        self.dropped = 0  # records the writer could not put in (the ring was full)

    def __reduce__(self) -> Any:  # a spawned child attaches to the same block by name
        return (_attach, (self.dtype.descr, self.capacity, self.shm.name))

    # -- the writer's side -----------------------------------------------------------------
    def offer(self, values: tuple[Any, ...]) -> bool:
        """Put one record in, or count it as dropped when the ring is full; never waits."""
        if len(values) < self.width and self._complete is not None:
            values = self._complete(values)
        count = self._count
        written = count[0]
        if written - count[1] >= self.capacity:
            self.dropped += 1
            return False
        self._pack(self._buf, HEAD + (written % self.capacity) * self._size, *values)
        count[0] = written + 1
        return True

    def offer_all(self, records: Sequence[tuple[Any, ...]]) -> bool:
        """Put all of ``records`` in, one after the other, or none of them (counted as
        dropped) when they do not all fit."""
        count = self._count
        written = count[0]
        if written + len(records) - count[1] > self.capacity:
            self.dropped += len(records)
            return False
        for i, values in enumerate(records):
            self._pack(self._buf, HEAD + ((written + i) % self.capacity) * self._size, *values)
        count[0] = written + len(records)
        return True

    # -- the reader's side -----------------------------------------------------------------
    @property
    def pending(self) -> int:
        """Records written and not yet taken."""
        return int(self._count[0] - self._count[1])

    def take(self) -> np.ndarray:
        """A copy of every record written and not yet taken, oldest first."""
        written, read = self._count[0], self._count[1]
        if written == read:
            return self.records[:0].copy()
        out = self.records[np.arange(read, written) % self.capacity]  # a copy
        self._count[1] = written
        return out

    def close(self) -> None:
        """Let go of the block (and remove it, on the side that made it)."""
        self._count.release()
        del self.records
        self._buf = None
        self.shm.close()
        if self.owner:
            self.shm.unlink()


def _attach(descr: Any, capacity: int, name: str) -> Ring:
    return Ring(np.dtype(descr), capacity, name=name)

