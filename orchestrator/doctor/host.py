"""The facts about this machine the doctor reads, gathered in one place so a test can give a
fake sysfs root, a fake /proc and fake limits instead."""

from __future__ import annotations

import ctypes
import os
import platform
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from orchestrator.control import realtime as rt

TIME_ERROR = 5  # adjtimex(2): the kernel's clock is not synchronised


def _ntp_state() -> int | None:
    """adjtimex(2) read-only (``modes`` 0): the clock state, or None where unavailable."""
    try:
        buf = ctypes.create_string_buffer(512)  # struct timex is ~208 bytes; modes first, 0
        return int(ctypes.CDLL(None, use_errno=True).adjtimex(buf))
    except (OSError, AttributeError):
        return None


def _free_bytes(path: Path) -> int:
    p = Path(path).resolve()
    while not p.exists() and p != p.parent:
        p = p.parent
    return shutil.disk_usage(p).free


@dataclass
class Host:
    """Where the checks look, and the process facts they judge."""

    sys_root: Path = Path("/sys")
    proc_root: Path = Path("/proc")
    euid: int = field(default_factory=os.geteuid)
    groups: set[int] = field(default_factory=lambda: set(os.getgroups()) | {os.getegid()})
    caps: int = field(default_factory=rt.effective_caps)
    limits: dict[str, int] = field(default_factory=rt.limits)
    kernel_version: str = field(default_factory=lambda: platform.uname().version)
    kernel_release: str = field(default_factory=lambda: platform.uname().release)
    ntp_state: int | None = field(default_factory=_ntp_state)
    pid: int = field(default_factory=os.getpid)
    free_bytes: Callable[[Path], int] = _free_bytes
    # whether this process may switch a thread to SCHED_FIFO (a real attempt by default)
    fifo_probe: Callable[[int], str | None] = rt.probe_fifo
    # what a port path is (a test's fake /dev reports its nodes as character devices)
    stat: Callable[[str], os.stat_result] = os.stat

    def sys(self, *parts: str) -> Path:
        """A path under the sysfs root."""
        return self.sys_root.joinpath(*parts)

    @property
    def virtual(self) -> bool:
        """Whether the CPU says it runs under a hypervisor (the ``hypervisor`` cpuinfo flag)."""
        try:
            text = (self.proc_root / "cpuinfo").read_text()
        except OSError:
            return False
        return any(line.startswith("flags") and " hypervisor" in line
                   for line in text.splitlines())

    def read_sys(self, *parts: str) -> str | None:
        """A sysfs attribute's text, stripped, or None when absent or unreadable."""
        try:
            return self.sys(*parts).read_text().strip()
        except OSError:
            return None
