"""Real-time measures for the control loop on Linux: SCHED_FIFO threads, locked memory, and the
permission checks that say how to grant them.

The protocol's ``realtime:`` section (``SCHEMA``, built into ``RealtimeSettings``) and the
command line's ``--rt PRIO`` ask for them; ``orchestrator.run.realtime_request`` applies them
to a run.
Everything here works on native thread ids (``threading.get_native_id``), so the hardware
drivers never need to know about priorities.
"""

from __future__ import annotations

import ctypes
import errno
import os
import platform
import resource
import sys
import threading
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

# mlockall(2) flags: the generic Linux values, and those of the architectures that differ
_MCL = {"ppc": (0x2000, 0x4000), "sparc": (0x2000, 0x4000), "alpha": (0x2000, 0x4000)}
CAP_IPC_LOCK = 14
CAP_SYS_NICE = 23
LIMITS_FILE = "/etc/security/limits.d/99-handshake.conf"
RT_GROUP = "realtime"
MEMLOCK_HEADROOM = 512 << 20  # bytes a run may still grow by once MCL_FUTURE is in force
# SCHED_FIFO priorities a run may ask for: the readers run one above, and 99 is the kernel's
PRIORITY_MIN, PRIORITY_MAX = 1, 98

SCHEMA: dict[str, Any] = {
    "type": "object",
    "additionalProperties": False,
    "description": "real-time measures for the control loop (Linux); `--rt PRIO` overrides "
                   "the priority. See docs/rig-pc.md for granting the permissions.",
    "properties": {
        "priority": {"type": "integer", "minimum": PRIORITY_MIN, "maximum": PRIORITY_MAX,
                     "description": "SCHED_FIFO priority of the control-loop thread; the key "
                                    "and sensor readers run one above it"},
        "lock_memory": {"type": "boolean", "default": False,
                        "description": "mlockall(MCL_CURRENT | MCL_FUTURE) once setup is done, "
                                       "so no page fault lands in a tick"},
        "cpu": {"description": "CPU (or CPUs) the control-loop thread is pinned to",
                "oneOf": [{"type": "integer", "minimum": 0},
                          {"type": "array", "items": {"type": "integer", "minimum": 0},
                           "minItems": 1, "uniqueItems": True}]},
    },
}


@dataclass(frozen=True, slots=True)
class RealtimeSettings:
    """What a run asks for; ``priority`` None means no real-time scheduling."""

    priority: int | None = None
    lock_memory: bool = False
    cpu: tuple[int, ...] = ()

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> RealtimeSettings:
        """Build from the protocol's (already validated) ``realtime:`` mapping."""
        data = data or {}
        cpu = data.get("cpu", ())
        cpus = (cpu,) if isinstance(cpu, int) else tuple(int(c) for c in cpu)
        prio = data.get("priority")
        return cls(None if prio is None else int(prio), bool(data.get("lock_memory", False)),
                   cpus)

    @property
    def wanted(self) -> bool:
        """True when anything real-time is asked for."""
        return self.priority is not None or self.lock_memory or bool(self.cpu)

    def as_dict(self) -> dict[str, Any]:
        """For the manifest."""
        return {"priority": self.priority, "lock_memory": self.lock_memory,
                "cpu": list(self.cpu)}


# --------------------------------------------------------------------------------------------
# Facts about this process


def effective_caps(status_path: str | Path = "/proc/self/status") -> int:
    """The effective capability mask of this process (0 where it cannot be read)."""
    try:
        for line in Path(status_path).read_text().splitlines():
            if line.startswith("CapEff:"):
                return int(line.split()[1], 16)
    except (OSError, ValueError, IndexError):
        pass
    return 0


def has_cap(cap: int, caps: int | None = None) -> bool:
    """Whether capability number ``cap`` is effective."""
    return bool((effective_caps() if caps is None else caps) >> cap & 1)


def limits() -> dict[str, int]:
    """The soft rtprio and memlock limits (``resource.RLIM_INFINITY`` is -1)."""
    return {"rtprio": resource.getrlimit(resource.RLIMIT_RTPRIO)[0],
            "memlock": resource.getrlimit(resource.RLIMIT_MEMLOCK)[0]}


def vm_size_bytes(status_path: str | Path = "/proc/self/status") -> int:
    """This process's mapped size, what mlockall(MCL_CURRENT) would lock."""
    try:
        for line in Path(status_path).read_text().splitlines():
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 0


def grant_fix(priority: int | None = None, memory: bool = False) -> str:
    """How to grant the permissions: a limits.d line for a group, or setcap on the interpreter."""
    lines = []
    if priority is not None:
        lines.append(f"@{RT_GROUP} - rtprio 95")
    if memory:
        lines.append(f"@{RT_GROUP} - memlock unlimited")
    caps = ",".join(c for c, on in (("cap_sys_nice", priority is not None),
                                    ("cap_ipc_lock", memory)) if on)
    python = os.path.realpath(sys.executable)
    return ("grant it with a limits.d line for a group, then log in again:\n"
            f"    sudo groupadd -f {RT_GROUP} && sudo usermod -aG {RT_GROUP} $USER\n"
            + "".join(f"    echo '{ln}' | sudo tee -a {LIMITS_FILE}\n" for ln in lines)
            + f"  or give this interpreter the capability: sudo setcap {caps}+ep {python}\n"
            "  (docs/rig-pc.md; --rt-optional runs without it, recorded in the manifest)")


def fifo_range() -> tuple[int, int]:
    """The SCHED_FIFO priorities this kernel accepts."""
    return os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)


def _range_problem(priority: int) -> str | None:
    lo, hi = max(PRIORITY_MIN, fifo_range()[0]), min(PRIORITY_MAX, fifo_range()[1])
    if lo <= priority <= hi:
        return None
    return f"priority {priority} is outside {lo}-{hi}; use --rt {lo}-{hi} (80 is usual)"


def _try_fifo(priority: int) -> OSError | None:
    """Switch a short-lived thread to SCHED_FIFO at ``priority``: the OS's refusal, or None."""
    why: list[OSError] = []

    def attempt() -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as exc:
            why.append(exc)

    t = threading.Thread(target=attempt, name="rt-probe")
    t.start()
    t.join()
    return why[0] if why else None


def probe_fifo(priority: int) -> str | None:
    """Try SCHED_FIFO at ``priority`` on a short-lived thread: None if granted, else why not.

    A real attempt, not a reading of limits: it covers CAP_SYS_NICE, RLIMIT_RTPRIO, cgroups
    without an rt budget and containers alike."""
    out_of_range = _range_problem(priority)
    if out_of_range:
        return out_of_range
    exc = _try_fifo(priority)
    return f"SCHED_FIFO {priority} refused ({exc.strerror or exc})" if exc else None


def memlock_problem(caps: int | None = None, lim: dict[str, int] | None = None,
                    need_bytes: int | None = None) -> str | None:
    """None when mlockall(MCL_CURRENT | MCL_FUTURE) can hold this run, else why not."""
    if has_cap(CAP_IPC_LOCK, caps):
        return None
    soft = (lim or limits())["memlock"]
    if soft == resource.RLIM_INFINITY:
        return None
    need = (vm_size_bytes() + MEMLOCK_HEADROOM) if need_bytes is None else need_bytes
    if soft >= need:
        return None
    return (f"the memlock limit is {soft >> 10} KiB, this run needs about {need >> 20} MiB "
            "locked (and no CAP_IPC_LOCK)")


@dataclass(frozen=True, slots=True)
class Refusal:
    """One thing the OS would refuse of a run's settings; ``grant`` names the permission
    (``"rtprio"``, ``"memlock"``) whose lack is the reason, None when granting one won't help."""

    text: str
    grant: str | None = None


def present_cpus(path: str | Path = "/sys/devices/system/cpu/present") -> list[int]:
    """The CPUs this machine has (the kernel's ``present`` list, e.g. ``0-3``)."""
    try:
        out: list[int] = []
        for part in Path(path).read_text().strip().split(","):
            first, _, last = part.partition("-")
            out.extend(range(int(first), int(last or first) + 1))
        return out
    except (OSError, ValueError):
        return list(range(os.cpu_count() or 1))


def _fifo_refusal(priority: int) -> Refusal | None:
    out_of_range = _range_problem(priority)
    if out_of_range:
        return Refusal(out_of_range)
    exc = _try_fifo(priority)
    if exc is None:
        return None
    why = f"SCHED_FIFO {priority} refused ({exc.strerror or exc})"
    if exc.errno != errno.EPERM:
        return Refusal(why)
    if not has_cap(CAP_SYS_NICE):
        return Refusal(f"{why}: rtprio limit {limits()['rtprio']}, no CAP_SYS_NICE", "rtprio")
    return Refusal(f"{why} although CAP_SYS_NICE is held: this process's cgroup has no "
                   "real-time budget (cpu.rt_runtime_us is 0, as in many containers); run on "
                   "the rig PC itself (docs/rig-pc.md)")


def _cpu_refusal(cpus: tuple[int, ...]) -> Refusal | None:
    present = present_cpus()
    absent = [c for c in cpus if c not in present]
    if absent:
        return Refusal(f"cpu {', '.join(map(str, absent))} does not exist on this machine "
                       f"(its CPUs: {', '.join(map(str, present))}); set realtime.cpu to one "
                       "of them")
    allowed = os.sched_getaffinity(0)
    barred = [c for c in cpus if c not in allowed]
    if barred:
        return Refusal(f"cpu {', '.join(map(str, barred))} is not available to this process "
                       f"(allowed: {', '.join(map(str, sorted(allowed)))}; taskset or a cgroup "
                       "cpuset restricts it)")
    return None


def refusals(settings: RealtimeSettings) -> list[Refusal]:
    """What the OS would refuse of ``settings``, one each (empty: all granted)."""
    found = [
        _fifo_refusal(settings.priority) if settings.priority is not None else None,
        Refusal(f"mlockall refused: {why}", "memlock")
        if settings.lock_memory and (why := memlock_problem()) else None,
        _cpu_refusal(settings.cpu) if settings.cpu else None,
    ]
    return [r for r in found if r is not None]


# --------------------------------------------------------------------------------------------
# Acting on threads and memory


def policy_of(tid: int) -> tuple[str, int]:
    """(policy name, priority) of a native thread id, read back from the kernel."""
    names = {os.SCHED_OTHER: "SCHED_OTHER", os.SCHED_FIFO: "SCHED_FIFO",
             os.SCHED_RR: "SCHED_RR", getattr(os, "SCHED_BATCH", -9): "SCHED_BATCH",
             getattr(os, "SCHED_IDLE", -8): "SCHED_IDLE"}
    pol = os.sched_getscheduler(tid)
    return names.get(pol, str(pol)), os.sched_getparam(tid).sched_priority


def set_fifo(tid: int, priority: int) -> None:
    """SCHED_FIFO at ``priority`` for one thread (OSError if refused)."""
    os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))


def set_normal(tid: int) -> None:
    """Back to SCHED_OTHER (the display, and the loop thread after a run)."""
    os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))


def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(None, use_errno=True)


def _mcl() -> tuple[int, int]:
    machine = platform.machine().lower()
    for prefix, flags in _MCL.items():
        if machine.startswith(prefix):
            return flags
    return 1, 2


def lock_memory() -> None:
    """mlockall(MCL_CURRENT | MCL_FUTURE); OSError with the errno if refused."""
    current, future = _mcl()
    if _libc().mlockall(current | future) != 0:
        err = ctypes.get_errno()
        raise OSError(err, os.strerror(err))


def unlock_memory() -> None:
    """munlockall(): undo ``lock_memory`` at the end of a run."""
    _libc().munlockall()


@dataclass
class Granted:
    """What a run actually got, for the manifest."""

    threads: dict[str, dict[str, Any]] = field(default_factory=dict)
    memory_locked: bool = False
    cpu: list[int] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    def note_thread(self, role: str, tid: int | None) -> None:
        """Read the policy of ``tid`` back from the kernel and keep it under ``role``."""
        if tid is None:
            return
        try:
            pol, prio = policy_of(tid)
        except OSError:  # the thread ended meanwhile
            return
        self.threads[role] = {"tid": tid, "policy": pol, "priority": prio}

    def as_dict(self) -> dict[str, Any]:
        """For the manifest."""
        return {"threads": self.threads, "memory_locked": self.memory_locked,
                "cpu": self.cpu, "problems": self.problems}
