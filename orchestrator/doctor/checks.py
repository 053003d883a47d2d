"""The doctor's checks, each a function of the ``Host`` facts (and the protocol) to ``Check``s."""

from __future__ import annotations

import grp
import os
import stat
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from orchestrator.control import realtime as rt
from orchestrator.doctor import FAIL, OK, WARN, Check
from orchestrator.doctor.host import TIME_ERROR, Host
from orchestrator.doctor.probe import ProbeResult

SERIAL_GROUPS = ("dialout", "uucp")
GOOD_CLOCKSOURCES = ("tsc", "kvm-clock", "arch_sys_counter", "hyperv_clocksource_tsc_page")
UDEV_RULE = ('ACTION=="add", SUBSYSTEM=="usb-serial", DRIVER=="ftdi_sio", '
             'ATTR{latency_timer}="1"')
MIN_PYTHON = (3, 11)
PTY_MAJORS = range(136, 144)  # Unix98 pty slaves (Documentation/admin-guide/devices.txt)


def is_device_path(port: str | None) -> bool:
    """A device node, not an emulator URL (``qbsim://``, ``fsrsim://``, ``loop://``)."""
    return bool(port) and "://" not in str(port)


def is_pseudo_terminal(port: str) -> bool:
    """A pty (``handshake emulate`` serves one): its other end is always held, by design."""
    try:
        st = os.stat(port)
    except OSError:
        return False
    return os.path.realpath(port).startswith("/dev/pts/") or (
        stat.S_ISCHR(st.st_mode) and os.major(st.st_rdev) in PTY_MAJORS)


def _group_name(gid: int) -> str:
    try:
        return grp.getgrgid(gid).gr_name
    except KeyError:
        return str(gid)


def check_group(host: Host, role: str, port: str | None) -> Check:
    """Membership of the group that owns the serial port (``dialout`` without a port)."""
    name = f"{role} port group"
    if host.euid == 0:
        return Check(name, OK, "running as root")
    if is_device_path(port) and is_pseudo_terminal(port):  # type: ignore[arg-type]
        return Check(name, OK, f"{port} is a pseudo-terminal (an emulator): yours")
    if is_device_path(port) and Path(port).exists():  # type: ignore[arg-type]
        gid = os.stat(port).st_gid  # type: ignore[arg-type]
        group = _group_name(gid)
        if gid in host.groups:
            return Check(name, OK, f"member of '{group}', which owns {port}")
        return Check(name, FAIL, f"not a member of '{group}', which owns {port}",
                     f"sudo usermod -aG {group} $USER, then log out and in again")
    member = [g for g in SERIAL_GROUPS if _gid(g) in host.groups]
    if member:
        return Check(name, OK, f"member of '{member[0]}'")
    return Check(name, WARN, "not a member of 'dialout' (the usual owner of serial ports)",
                 "sudo usermod -aG dialout $USER, then log out and in again")


def _gid(group: str) -> int | None:
    try:
        return grp.getgrnam(group).gr_gid
    except KeyError:
        return None


def holders(host: Host, port: str) -> list[tuple[int, str]]:
    """(pid, command) of the other processes with ``port`` open, from /proc/*/fd."""
    target = os.path.realpath(port)
    out: list[tuple[int, str]] = []
    try:
        pids = [p for p in os.listdir(host.proc_root) if p.isdigit()]
    except OSError:
        return out
    for pid in pids:
        if int(pid) == host.pid:
            continue
        fd_dir = host.proc_root / pid / "fd"
        try:
            links = [os.readlink(fd_dir / fd) for fd in os.listdir(fd_dir)]
        except OSError:  # gone, or not ours to look at
            continue
        if target in links:
            try:
                comm = (host.proc_root / pid / "comm").read_text().strip()
            except OSError:
                comm = "?"
            out.append((int(pid), comm))
    return out


def _kind(mode: int) -> str:
    """What a non-device path is, for the message."""
    return ("directory" if stat.S_ISDIR(mode) else "regular file" if stat.S_ISREG(mode) else
            "block device" if stat.S_ISBLK(mode) else "socket" if stat.S_ISSOCK(mode) else
            "named pipe" if stat.S_ISFIFO(mode) else "special file")


def check_port(host: Host, role: str, port: str | None) -> Check:
    """The port is a character device (a serial port) and no other process holds it."""
    name = f"{role} port"
    if not port:
        return Check(name, WARN, "no port given", f"pass --{role} PORT (see `handshake ports`)")
    if not is_device_path(port):
        return Check(name, OK, f"{port} (emulated: nothing to check)")
    try:
        mode = host.stat(port).st_mode
    except OSError:
        return Check(name, FAIL, f"{port} does not exist",
                     "plug the device in, or find its name with `handshake ports`")
    if is_pseudo_terminal(port):
        return Check(name, OK, f"{port} is a pseudo-terminal (an emulator holds its other end)")
    if not stat.S_ISCHR(mode):
        return Check(name, FAIL, f"{port} is a {_kind(mode)}, not a serial device",
                     f"pass the adapter's device node as --{role}, e.g. /dev/ttyUSB0 "
                     "(find it with `handshake ports`)")
    held = holders(host, port)
    if held:
        who = ", ".join(f"pid {p} ({c})" for p, c in held)
        return Check(name, FAIL, f"{port} is held by {who}",
                     "close that program (a serial monitor, another session)")
    return Check(name, OK, f"{port} exists and no other process holds it")


def check_latency_timer(host: Host, port: str | None) -> Check:
    """The FTDI latency timer of the hand's port: 1 ms wanted (16 ms is the driver default)."""
    name = "hand FTDI latency timer"
    if port is None or not is_device_path(port):
        return Check(name, OK, "no USB-serial hand port to check")
    dev = os.path.basename(os.path.realpath(port))
    attr = ("bus", "usb-serial", "devices", dev, "latency_timer")
    value = host.read_sys(*attr)
    if value is None:
        if dev.startswith("ttyUSB"):
            return Check(name, WARN, f"cannot read /sys/{'/'.join(attr)}",
                         "check that the hand's adapter uses the ftdi_sio driver")
        return Check(name, OK, f"{dev} is not an FTDI adapter (no latency timer)")
    if value == "1":
        return Check(name, OK, f"{dev}: 1 ms")
    return Check(name, FAIL, f"{dev}: {value} ms (every reply waits up to that long; 1 wanted)",
                 f"echo 1 | sudo tee /sys/{'/'.join(attr)}; to keep it, put "
                 f"'{UDEV_RULE}' in /etc/udev/rules.d/99-ftdi-latency.rules")


def check_limits(host: Host, settings: rt.RealtimeSettings) -> list[Check]:
    """The rtprio and memlock limits, against what the protocol asks for."""
    out = []
    lim = host.limits
    if rt.has_cap(rt.CAP_SYS_NICE, host.caps):
        out.append(Check("rtprio limit", OK, "CAP_SYS_NICE: any SCHED_FIFO priority"))
    else:
        want = settings.priority
        have = lim["rtprio"]
        fix = rt.grant_fix(want or 80).replace("\n", " ")
        if want is not None and have < want:
            out.append(Check("rtprio limit", FAIL,
                             f"{have}, the protocol asks for priority {want}", fix))
        elif have <= 0:
            out.append(Check("rtprio limit", WARN, "0: `--rt` will be refused", fix))
        else:
            out.append(Check("rtprio limit", OK, f"{have} (up to --rt {have})"))
    if rt.has_cap(rt.CAP_IPC_LOCK, host.caps):
        out.append(Check("memlock limit", OK, "CAP_IPC_LOCK: memory can be locked"))
    else:
        why = rt.memlock_problem(host.caps, lim)
        fix = rt.grant_fix(None, memory=True).replace("\n", " ")
        if why is None:
            out.append(Check("memlock limit", OK, "unlimited"))
        elif settings.lock_memory:
            out.append(Check("memlock limit", FAIL, f"{why}; the protocol asks for it", fix))
        else:
            out.append(Check("memlock limit", WARN, f"{why}: `--lock-memory` will be refused",
                             fix))
    return out


def check_kernel(host: Host) -> list[Check]:
    """PREEMPT_RT (optional) and the CPU frequency governor."""
    out = []
    if host.read_sys("kernel", "realtime") == "1" or "PREEMPT_RT" in host.kernel_version:
        out.append(Check("kernel", OK, f"{host.kernel_release} is PREEMPT_RT"))
    else:
        out.append(Check("kernel", WARN, f"{host.kernel_release} is not PREEMPT_RT (optional: "
                         "SCHED_FIFO on a standard kernel met the targets in docs/rig-pc.md)",
                         "install the distribution's real-time kernel (linux-image-rt-amd64 "
                         "on Debian) for tighter worst cases"))
    cpu_dir = host.sys("devices", "system", "cpu")
    govs = {}
    for gov in sorted(cpu_dir.glob("cpu[0-9]*/cpufreq/scaling_governor")):
        try:
            govs[gov.parent.parent.name] = gov.read_text().strip()
        except OSError:
            continue
    if not govs:
        out.append(Check("CPU governor", OK, "no frequency scaling exposed (fixed clock or VM)"))
    elif all(g == "performance" for g in govs.values()):
        out.append(Check("CPU governor", OK, "performance on every CPU"))
    else:
        slow = sorted({g for g in govs.values() if g != "performance"})
        out.append(Check("CPU governor", WARN, f"{', '.join(slow)} (frequency changes add "
                         "wake-up latency)", "sudo cpupower frequency-set -g performance"))
    return out


def check_timer(result: ProbeResult, rate_hz: float = 1000.0, *,
                virtual: bool = False) -> Check:
    """Judge the timer probe against the loop's period; on a virtual machine the fix says
    that the stalls are the hypervisor's, which no setting inside the guest removes."""
    period = 1.0 / rate_hz
    p50, p99, mx = (result.percentile(50), result.percentile(99),
                    float(result.lateness_s.max()) if result.lateness_s.size else 0.0)
    text = (f"{result.lateness_s.size} wake-ups at 1 kHz ({result.policy}): p50 "
            f"{p50 * 1e6:.0f} us, p99 {p99 * 1e6:.0f} us, max {mx * 1e6:.0f} us; "
            f"{result.missed_pct:.2f}% deadlines would be missed")
    fix = ("grant real-time scheduling and run with --rt 80 (docs/rig-pc.md); close CPU-heavy "
           "programs (video, browsers, analyses)")
    if virtual:
        fix = ("this is a virtual machine: its hypervisor pauses it for milliseconds, which no "
               "setting inside it removes; run sessions on a bare-metal rig PC (docs/rig-pc.md)")
    if p99 > period or result.missed_pct >= 0.5:
        return Check("timer latency", FAIL, text, fix)
    if mx > period:
        return Check("timer latency", WARN, text, fix)
    return Check("timer latency", OK, text)


def needed_bytes(protocol: Any) -> int:
    """The free space ``run`` will insist on: the same estimate and factor as its own
    refusal (``storage.space_problem``), so the doctor and the run never disagree."""
    from orchestrator.protocol.schedule import build_schedule
    from orchestrator.recording import storage

    trials = build_schedule(protocol, "doctor").trials
    return storage.SAFETY_FACTOR * storage.estimate_session_bytes(protocol, trials)


def check_disk(host: Host, sessions: Path, protocol: Any | None) -> Check:
    """Free space where the session folders go, against what the protocol will write."""
    from orchestrator.recording.storage import folder_problem

    not_a_folder = folder_problem(sessions)
    if not_a_folder is not None:
        return Check("disk space", FAIL, not_a_folder.split("; ")[0],
                     "pass --sessions a folder (default ./sessions)")
    free = host.free_bytes(sessions)
    if protocol is None:
        state = OK if free > (1 << 30) else WARN
        return Check("disk space", state, f"{free >> 20} MiB free for {sessions}",
                     "free some space, or pass --sessions on another disk")
    need = needed_bytes(protocol)
    text = (f"{free >> 20} MiB free for {sessions}; a session needs {need >> 20} MiB free "
            "(twice what the protocol may write)")
    if free < need:
        return Check("disk space", FAIL, text, "free some space, or use --sessions elsewhere")
    if free < 10 * need:
        return Check("disk space", WARN, text + " (less than ten sessions' worth)",
                     "free some space before the next participants")
    return Check("disk space", OK, text)


def check_clock(host: Host) -> list[Check]:
    """The clock source, and whether NTP has synchronised the clock (journal UTC stamps)."""
    out = []
    src = host.read_sys("devices", "system", "clocksource", "clocksource0",
                        "current_clocksource")
    if src is None:
        out.append(Check("clock source", WARN, "cannot read the current clock source"))
    elif src in GOOD_CLOCKSOURCES:
        out.append(Check("clock source", OK, src))
    else:
        out.append(Check("clock source", WARN, f"{src} (slow to read: each clock read costs "
                         "microseconds)", "boot with clocksource=tsc if the CPU's TSC is "
                         "stable (dmesg | grep -i tsc)"))
    if host.ntp_state is None:
        out.append(Check("NTP", WARN, "cannot ask the kernel (adjtimex)"))
    elif host.ntp_state == TIME_ERROR:
        out.append(Check("NTP", WARN, "the clock is not synchronised (UTC stamps in the "
                         "journal and manifest may be off)", "sudo timedatectl set-ntp true"))
    else:
        out.append(Check("NTP", OK, "the clock is synchronised"))
    return out


def extras() -> tuple[list[str], list[str]]:
    """(installed, missing) optional extras of the handshake distribution."""
    from orchestrator.recording.provenance import DISTRIBUTION

    try:
        reqs = metadata.requires(DISTRIBUTION) or []
        names = metadata.metadata(DISTRIBUTION).get_all("Provides-Extra") or []
    except metadata.PackageNotFoundError:
        return [], []
    have: list[str] = []
    miss: list[str] = []
    for extra in names:
        pkgs = [r.split(";")[0].strip() for r in reqs
                if f'extra == "{extra}"' in r or f"extra == '{extra}'" in r]
        ok = all(_installed(p) for p in pkgs)
        (have if ok else miss).append(extra)
    return have, miss


def _installed(requirement: str) -> bool:
    name = requirement
    for sep in "<>=!~[ ":
        name = name.split(sep)[0]
    try:
        metadata.version(name)
        return True
    except metadata.PackageNotFoundError:
        return False


def check_python(version: tuple[int, ...] = tuple(sys.version_info[:3])) -> list[Check]:
    """The Python version, and which extras are installed."""
    from orchestrator.recording.provenance import git_commit

    out = []
    text = ".".join(map(str, version))
    if tuple(version[:2]) < MIN_PYTHON:
        out.append(Check("python", FAIL, f"{text}; handshake needs 3.11 or newer",
                         "install Python 3.11+ and reinstall handshake into it"))
    else:
        git = git_commit()
        where = (f", commit {git['commit'][:12]}{' (modified)' if git['dirty'] else ''}"
                 if git else "")
        out.append(Check("python", OK, f"{text} at {sys.executable}{where}"))
    have, miss = extras()
    text = f"installed: {', '.join(have) or 'none'}"
    if miss:
        text += f"; not installed: {', '.join(miss)}"
    out.append(Check("extras", OK, text))
    return out
