"""Errors that say the likely cause: ``handshake run`` without ``--hand`` asks for the hand's
port (not for a simulated rig to be registered), and a port that answers like the other
device says the ports look swapped. Nothing is left behind: no session folder, no motor on."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from hardware.qb import codec
from hardware.qb.wiretap import read_tap
from tests.conftest import one_line, read_line_matching, stop_process

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def handshake(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=REPO, env=ENV,
                          stdin=subprocess.DEVNULL)


def emulate(*args: str) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", "emulate", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, cwd=REPO, env=ENV)
    return proc, read_line_matching(proc.stdout, r"/dev/pts/\d+", 10)


def test_run_without_hand_asks_for_the_port_and_suggests_ports_or_dry_run(tmp_path):
    done = handshake("run", "protocols/step.yaml", "--participant", "P01",
                     "--sessions", str(tmp_path / "s"))
    assert done.returncode == 2
    assert one_line(done) == (
        "handshake run needs the hand's port: the hand's port (qbsim://rig, from "
        "rigs/sim.yaml:12) is the simulated rig; pass --hand PORT (find it with `handshake "
        "ports`) or --rig FILE with the rig's ports (`handshake rig init` writes one), or try "
        "the protocol on the simulated rig with `handshake dry-run`")
    assert "register" not in done.stderr and "power supply" not in done.stderr
    assert not (tmp_path / "s").exists()


def test_run_with_a_hand_but_no_sensors_asks_for_the_board_port(tmp_path):
    done = handshake("run", "protocols/step.yaml", "--participant", "P01", "--hand",
                     "/dev/ttyUSB7", "--sessions", str(tmp_path / "s"))
    assert done.returncode == 2
    assert one_line(done).startswith("handshake run needs the sensor board's port: the "
                                     "sensor board's port (fsrsim://rig, from rigs/sim.yaml:16)"
                                     " is the simulated")
    assert not (tmp_path / "s").exists()


def run_on(tmp_path: Path, other_device: str, *, swapped: bool
           ) -> tuple[subprocess.CompletedProcess, Path, str, str]:
    """``handshake run`` with a tapped emulated SoftHand and ``other_device``: the hand's
    port given as --sensors and the other's as --hand when ``swapped``, else the other's as
    --sensors. Returns the run, the hand's wire tap, the hand's port and the other's."""
    tap = tmp_path / "hand.tap"
    hand, hand_port = emulate("qb-hand", "--wiretap", str(tap))
    other, other_port = emulate(other_device)
    ports = (other_port, hand_port) if swapped else (hand_port, other_port)
    try:
        done = handshake("run", "protocols/step.yaml", "--participant", "P01",
                         "--hand", ports[0], "--sensors", ports[1],
                         "--sessions", str(tmp_path / "s"), "--force")
    finally:
        stop_process(hand)
        stop_process(other)
    return done, tap, hand_port, other_port


def test_a_hand_port_answering_like_the_sensor_board_says_the_ports_look_swapped(tmp_path):
    done, tap, hand_port, board_port = run_on(tmp_path, "fsr-board", swapped=True)
    assert done.returncode == 2
    line = one_line(done)
    assert line.startswith(f"not started: SoftHand on {board_port}: this port answers like "
                           "the sensor board, not the SoftHand (it sends the FSR board's lines")
    assert line.endswith(f"the ports look swapped; try --hand {hand_port} --sensors "
                         f"{board_port}")
    assert "power supply" not in line
    assert not tap.exists() or not read_tap(tap)  # the real hand was never written to
    assert not list((tmp_path / "s").glob("*/*"))


def test_a_sensor_port_answering_like_the_softhand_says_the_ports_look_swapped(tmp_path):
    done, tap, hand_port, other_port = run_on(tmp_path, "qb-hand", swapped=False)
    assert done.returncode == 2
    line = one_line(done)
    assert f"on {other_port}: this port answers like the SoftHand, not the sensor board (it " \
           "answers a SoftHand ping): the ports look swapped" in line
    frames = [f for _, f in read_tap(tap)]
    assert frames and codec.CMD_SET_INPUTS not in {f[4] for f in frames}  # never driven
    assert not any(f[4] == codec.CMD_ACTIVATE and f[5] & 1 for f in frames if len(f) > 5)
    assert not list((tmp_path / "s").glob("*/*"))


def test_a_port_that_cannot_be_opened_leaves_no_session_folder(tmp_path):
    done = handshake("run", "protocols/step.yaml", "--participant", "P01",
                     "--hand", str(tmp_path / "ttyUSB9"), "--sensors", str(tmp_path / "ttyACM9"),
                     "--sessions", str(tmp_path / "s"), "--force")
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    line = done.stderr.strip().splitlines()[-1]  # after the doctor's findings (--force)
    assert line.startswith(f"not started: SoftHand on {tmp_path / 'ttyUSB9'}: cannot open the "
                           "port (")
    assert (tmp_path / "s").is_dir()  # the sessions folder itself may stay ...
    assert not list((tmp_path / "s").iterdir())  # ... but no participant or session in it
