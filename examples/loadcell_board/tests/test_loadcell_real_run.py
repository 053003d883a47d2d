"""``handshake run`` on a rig whose ports are the SoftHand emulator and the load-cell board's
own-process emulator, each on its pty, driven at a terminal as an operator would: the checklist,
the q0 trial started, ``x``. The hand is opened, the run says why, and the trial file recorded
the load cell's millinewtons through the reader thread on the wall clock."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

pexpect = pytest.importorskip("pexpect")

RIG = Path(__file__).resolve().parent.parent / "rig.yaml"
ANSI = re.compile(r"\x1b\[[0-9;?]*[a-zA-Z]")
FORCE_MN = 20  # a light touch the emulated board reads, with the HX711's noise


@pytest.fixture
def ports() -> Iterator[tuple[str, str]]:
    """(hand pty, board pty), each served by its emulator in a process of its own."""
    procs = [subprocess.Popen([sys.executable, "-m", "orchestrator", "emulate", *args],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
             for args in (("qb-hand",),
                          ("loadcell_board", "--force-n", str(FORCE_MN / 1000)))]
    try:
        paths = [p.stdout.readline().strip() for p in procs if p.stdout is not None]
        assert all(p.startswith("/dev/") for p in paths), paths
        yield paths[0], paths[1]
    finally:
        for p in procs:
            p.terminate()
            p.wait(timeout=10)


class Screen:
    def __init__(self, command: str) -> None:
        self.child = pexpect.spawn("bash", ["-c", command + "; echo EXIT=$?"],
                                   encoding="utf-8", timeout=30, dimensions=(24, 80))
        self.raw = ""

    def wait(self, pattern: str, timeout_s: float = 30.0) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            try:
                self.raw += self.child.read_nonblocking(65536, timeout=0.05)
            except pexpect.TIMEOUT:
                pass
            except pexpect.EOF:
                time.sleep(0.05)
            if re.search(pattern, ANSI.sub("", self.raw)):
                return
        raise AssertionError(f"no /{pattern}/ on the screen:\n{ANSI.sub('', self.raw)[-1500:]}")


def test_a_run_on_the_load_cell_over_a_pty_records_it_and_x_opens_the_hand(
        tmp_path: Path, ports: tuple[str, str]) -> None:
    hand, board = ports
    rig = tmp_path / "lab.yaml"
    rig.write_text(RIG.read_text().replace('"qbsim://rig"', f'"{hand}"')
                   .replace('"loadcellsim://rig"', f'"{board}"'))
    sessions = tmp_path / "sessions"
    # --force as the other terminal tests: a VM's timer check is not what this test is about
    screen = Screen(f"{sys.executable} -m orchestrator run user_study --rig {rig} "
                    f"--participant P01 --sessions {sessions} --force")
    for n in (1, 2, 3):
        screen.wait(rf"\[{n}/3\]")
        screen.child.send("y")
    screen.wait(r"calibrate_q0 .* ready")
    screen.child.send("\r")
    screen.wait(r"manual")
    time.sleep(1.0)  # a second of samples at 80 Hz
    screen.child.send("x")
    screen.wait(r"EXIT=\d+")
    assert "EXIT=3" in screen.raw and "operator pressed x" in ANSI.sub("", screen.raw)
    folder = next(sessions.glob("P01/*"))
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["hardware"]["sensors"] == f"load-cell board on {board}"  # its device, named
    assert manifest["status"] == "aborted"
    end = [json.loads(line) for line in (folder / "journal.jsonl").read_text().splitlines()]
    assert any(e.get("event") == "run_ended" and e.get("hand_opened") for e in end)
    with (folder / "01-calibrate_q0.csv").open(newline="") as f:
        raws = [int(r["FSR1_raw"]) for r in csv.DictReader(f) if r["FSR1_raw"]]
    assert len(raws) > 50
    assert all(abs(mn - FORCE_MN) <= 30 for mn in raws)
