"""``handshake doctor`` reports each ✗ case, simulated with a fake sysfs root, a fake /proc and
fake limits passed in; a healthy fake host has none."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import numpy as np
import pytest

from orchestrator.cli import main
from orchestrator.control import realtime as rt
from orchestrator.doctor import FAIL, OK, WARN, failures
from orchestrator.doctor import checks as c
from orchestrator.doctor.diagnose import diagnose
from orchestrator.doctor.host import TIME_ERROR, Host
from orchestrator.doctor.probe import ProbeResult
from orchestrator.protocol import load_protocol

ROOT = Path(__file__).resolve().parents[1]
ALL_CAPS = (1 << rt.CAP_SYS_NICE) | (1 << rt.CAP_IPC_LOCK)
QUIET = ProbeResult(np.full(1000, 20e-6), "SCHED_FIFO 80")


def fake_sys(root: Path, *, latency: str = "1", governor: str = "performance",
             clocksource: str = "tsc", realtime: bool = True, dev: str = "ttyUSB0") -> Path:
    def put(rel: str, text: str) -> None:
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text + "\n")

    put(f"bus/usb-serial/devices/{dev}/latency_timer", latency)
    for cpu in ("cpu0", "cpu1"):
        put(f"devices/system/cpu/{cpu}/cpufreq/scaling_governor", governor)
    put("devices/system/clocksource/clocksource0/current_clocksource", clocksource)
    if realtime:
        put("kernel/realtime", "1")
    return root


def fake_port(tmp: Path, name: str = "ttyUSB0") -> Path:
    port = tmp / "dev" / name
    port.parent.mkdir(exist_ok=True)
    port.write_text("")
    return port


def fake_dev_stat(tmp: Path):
    """``os.stat``, except that the nodes of the fake ``tmp/dev`` are character devices, as
    the serial ports they stand for are (their file is only there for the /proc fd links)."""
    dev = tmp / "dev"

    def fake(path: str) -> os.stat_result:
        st = os.stat(path)
        if Path(path).parent != dev:
            return st
        fields = list(st)
        fields[0] = stat.S_IFCHR | 0o660
        return os.stat_result(fields)

    return fake


def host(tmp: Path, **kw) -> Host:
    proc = tmp / "proc"
    proc.mkdir(exist_ok=True)
    port_gid = os.stat(tmp).st_gid
    if "sys_root" not in kw:
        kw["sys_root"] = fake_sys(tmp / "sys")
    base = dict(proc_root=proc, euid=1000,
                groups={port_gid}, caps=ALL_CAPS, limits={"rtprio": 0, "memlock": 64 << 10},
                kernel_version="#1 SMP PREEMPT_RT", kernel_release="6.1.0-rt",
                ntp_state=0, pid=os.getpid(), free_bytes=lambda _p: 100 << 30,
                fifo_probe=lambda _prio: None, stat=fake_dev_stat(tmp))
    base.update(kw)
    return Host(**base)


def run(tmp: Path, h: Host, protocol=None, probe=QUIET, **kw):
    port = fake_port(tmp)
    kw.setdefault("hand", str(port))
    kw.setdefault("sensors", str(port))
    return diagnose(host=h, protocol=protocol, probe=probe, sessions=tmp / "s", **kw)


def by_name(found, name):
    return next(x for x in found if x.name == name)


def test_healthy_host_has_no_failure(tmp_path):
    found = run(tmp_path, host(tmp_path))
    assert failures(found) == [], [x.line() for x in found]
    assert {x.name for x in found} >= {
        "hand port group", "hand port", "sensors port", "hand FTDI latency timer",
        "rtprio limit", "memlock limit", "kernel", "CPU governor", "timer latency",
        "disk space", "clock source", "NTP", "python", "extras"}


def test_not_in_the_ports_group_is_a_failure(tmp_path):
    found = run(tmp_path, host(tmp_path, groups={424242}))
    chk = by_name(found, "hand port group")
    assert chk.status == FAIL and "usermod -aG" in chk.fix


def test_missing_port_is_a_failure(tmp_path):
    found = run(tmp_path, host(tmp_path), hand=str(tmp_path / "dev" / "ttyUSB9"))
    chk = by_name(found, "hand port")
    assert chk.status == FAIL and "does not exist" in chk.detail and "handshake ports" in chk.fix


def test_port_held_by_another_process_is_a_failure(tmp_path):
    port = fake_port(tmp_path)
    other = tmp_path / "proc" / "4321"
    (other / "fd").mkdir(parents=True)
    (other / "comm").write_text("minicom\n")
    os.symlink(port, other / "fd" / "3")
    found = run(tmp_path, host(tmp_path))
    chk = by_name(found, "hand port")
    assert chk.status == FAIL and "pid 4321 (minicom)" in chk.detail


@pytest.mark.parametrize("kind", ["regular file", "directory"])
def test_a_path_that_is_not_a_character_device_is_not_a_port(tmp_path, kind):
    path = tmp_path / "not-a-port"
    path.mkdir() if kind == "directory" else path.write_text("root:x:0:0\n")
    found = run(tmp_path, host(tmp_path, stat=os.stat), hand=str(path))
    chk = by_name(found, "hand port")
    assert chk.status == FAIL and f"{path} is a {kind}, not a serial device" in chk.detail
    assert "handshake ports" in chk.fix


def test_ftdi_latency_timer_above_1_ms_is_a_failure(tmp_path):
    h = host(tmp_path, sys_root=fake_sys(tmp_path / "sys", latency="16"))
    chk = by_name(run(tmp_path, h), "hand FTDI latency timer")
    assert chk.status == FAIL and "16 ms" in chk.detail
    assert "latency_timer" in chk.fix and "udev" in chk.fix


def test_rtprio_limit_below_the_protocols_priority_is_a_failure(tmp_path):
    proto = tmp_path / "p.yaml"
    proto.write_text((ROOT / "protocols/step.yaml").read_text()
                     + "realtime: {priority: 80, lock_memory: true}\n")
    h = host(tmp_path, caps=0, limits={"rtprio": 10, "memlock": 64 << 10})
    found = run(tmp_path, h, protocol=load_protocol(proto), hand=None, sensors=None)
    rtprio, memlock = by_name(found, "rtprio limit"), by_name(found, "memlock limit")
    assert rtprio.status == FAIL and "priority 80" in rtprio.detail and "limits.d" in rtprio.fix
    assert memlock.status == FAIL and "memlock unlimited" in memlock.fix
    # without a request they only warn that --rt would be refused
    h0 = host(tmp_path, caps=0, limits={"rtprio": 0, "memlock": 64 << 10})
    found = run(tmp_path, h0)
    assert by_name(found, "rtprio limit").status == WARN
    assert by_name(found, "memlock limit").status == WARN


def test_kernel_governor_clocksource_and_ntp_warn(tmp_path):
    h = host(tmp_path, sys_root=fake_sys(tmp_path / "sys", governor="powersave",
                                         clocksource="hpet", realtime=False),
             kernel_version="#1 SMP PREEMPT_DYNAMIC", ntp_state=TIME_ERROR)
    found = run(tmp_path, h)
    assert by_name(found, "kernel").status == WARN
    gov = by_name(found, "CPU governor")
    assert gov.status == WARN and "cpupower" in gov.fix
    assert by_name(found, "clock source").status == WARN
    assert by_name(found, "NTP").status == WARN


def test_slow_timer_is_a_failure(tmp_path):
    late = np.concatenate([np.full(900, 50e-6), np.full(100, 3e-3)])  # p99 3 ms
    chk = by_name(run(tmp_path, host(tmp_path), probe=ProbeResult(late, "SCHED_OTHER")),
                  "timer latency")
    assert chk.status == FAIL and "--rt" in chk.fix
    assert c.check_timer(QUIET).status == OK


def test_a_slow_timer_on_a_virtual_machine_blames_the_hypervisor(tmp_path):
    h = host(tmp_path)
    (tmp_path / "proc" / "cpuinfo").write_text("processor\t: 0\nflags\t\t: fpu tsc hypervisor\n")
    late = np.concatenate([np.full(990, 50e-6), np.full(10, 6e-3)])  # 6 ms pauses
    chk = by_name(run(tmp_path, h, probe=ProbeResult(late, "SCHED_FIFO 80")), "timer latency")
    assert chk.status == FAIL and "virtual machine" in chk.fix and "bare-metal" in chk.fix
    (tmp_path / "proc" / "cpuinfo").write_text("processor\t: 0\nflags\t\t: fpu tsc\n")
    chk = by_name(run(tmp_path, h, probe=ProbeResult(late, "SCHED_FIFO 80")), "timer latency")
    assert chk.status == FAIL and "virtual machine" not in chk.fix


def test_too_little_disk_for_the_protocol_is_a_failure(tmp_path):
    protocol = load_protocol(ROOT / "protocols/user_study.yaml")
    h = host(tmp_path, free_bytes=lambda _p: 1 << 20)
    chk = by_name(run(tmp_path, h, protocol=protocol, hand=None, sensors=None), "disk space")
    assert chk.status == FAIL and "MiB" in chk.detail


def test_sessions_at_a_regular_file_is_a_disk_failure(tmp_path):
    afile = tmp_path / "passwd"
    afile.write_text("")
    protocol = load_protocol(ROOT / "protocols/step.yaml")
    found = diagnose(host=host(tmp_path), protocol=protocol, probe=QUIET, sessions=afile,
                     hand=None, sensors=None)
    chk = by_name(found, "disk space")
    assert chk.status == FAIL and f"{afile} is a file, not a folder" in chk.detail
    assert "--sessions" in chk.fix


def test_old_python_is_a_failure():
    assert c.check_python((3, 10, 4))[0].status == FAIL
    assert c.check_python((3, 12, 0))[0].status == OK


def test_emulated_ports_need_no_checks(tmp_path):
    found = run(tmp_path, host(tmp_path), hand="qbsim://rig", sensors="fsrsim://rig")
    assert by_name(found, "hand port").status == OK
    assert by_name(found, "hand FTDI latency timer").status == OK


def test_doctor_command_prints_json_and_exits_by_failures(tmp_path, capsys):
    code = main(["doctor", "--json", "--probe-seconds", "0.05",
                 "--hand", str(tmp_path / "no-such-port")])
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is False and code == 1
    bad = [x for x in out["checks"] if x["status"] == "fail"]
    assert any(x["name"] == "hand port" for x in bad)


@pytest.mark.parametrize("force", [False, True])
def test_run_refuses_on_a_doctor_failure_unless_forced(tmp_path, capsys, force):
    missing = str(tmp_path / "ttyUSB7")
    argv = ["run", str(ROOT / "protocols/step.yaml"), "--participant", "p01", "--hand",
            missing, "--sensors", missing, "--sessions", str(tmp_path / "s")]
    code = main(argv + (["--force"] if force else []))
    err = capsys.readouterr().err
    assert f"✗ hand port: {missing} does not exist" in err
    if not force:
        assert code == 2 and "--force" in err
        assert not (tmp_path / "s").exists()
        return
    assert code == 1  # forced past the doctor, then the port really is missing
    assert f"not started: SoftHand on {missing}: cannot open the port" in err
    # a run that never started keeps no session folder (a port that fails to open)
    assert not list((tmp_path / "s").glob("p01/*"))


def test_a_pseudo_terminal_is_not_held_by_its_emulator(tmp_path):
    import pty

    master, slave = pty.openpty()
    try:
        port = os.ttyname(slave)
        other = tmp_path / "proc" / "4321"
        (other / "fd").mkdir(parents=True)
        os.symlink(port, other / "fd" / "5")  # the emulator holds the other end, by design
        found = run(tmp_path, host(tmp_path), hand=port, sensors=port)
        assert by_name(found, "hand port").status == OK
        assert by_name(found, "hand port group").status == OK
    finally:
        os.close(master)
        os.close(slave)


@pytest.mark.parametrize("margin", [-1, 0])
def test_the_doctor_and_the_run_refuse_at_the_same_free_space(tmp_path, monkeypatch, margin):
    from orchestrator.protocol.schedule import build_schedule
    from orchestrator.recording import storage

    protocol = load_protocol(ROOT / "protocols/step.yaml")
    trials = build_schedule(protocol, "doctor").trials
    free = storage.SAFETY_FACTOR * storage.estimate_session_bytes(protocol, trials) + margin
    monkeypatch.setattr(storage, "free_bytes", lambda _p: free)  # the disk, not the rule
    h = host(tmp_path, free_bytes=lambda _p: free)
    chk = by_name(run(tmp_path, h, protocol=protocol, hand=None, sensors=None), "disk space")
    refused = storage.space_problem(tmp_path / "s", protocol, trials) is not None
    assert (chk.status == FAIL) == refused == (margin < 0)
