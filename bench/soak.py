"""Soak: a long session at 1 kHz on the virtual clock keeps memory flat and loses no row.

    python bench/soak.py                # 3 simulated minutes (about 20 s)
    python bench/soak.py --hours 2      # the full figure: 7.2 million ticks

One step trial holds 8000 then 15000 ticks for half the session each (protocol ``rate_hz:
1000``, the board at 200 Hz), through the production Orchestrator, drivers and emulators with
the simulated participant. Printed: RSS at start, at every tenth of the run and at the end
(from /proc/self/statm); the growth per simulated hour; ticks the loop logged vs rows on disk
(and that the ``t`` column steps by exactly 1 ms, so no tick is missing); the run's speed
against the simulated time (the ratio: simulated seconds per wall second).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from hardware import urls
from hardware.fsr.driver import FsrBoard
from hardware.qb.driver import SoftHand
from hardware.sim import registry
from hardware.sim.world import SimWorld
from orchestrator.control.clock import VirtualClock
from orchestrator.core.seeds import sim_participant_seed
from orchestrator.operator.inputs import OperatorInput
from orchestrator.run.launch import execute, prepare_new, unique_rig_name
from orchestrator.simulation import population
from orchestrator.simulation.operator import SimulatedOperator
from orchestrator.simulation.participant import SimulatedParticipant

RATE_HZ = 1000
PAGE = os.sysconf("SC_PAGE_SIZE")
WARMUP_S = 60.0


def rss_mb() -> float:
    """Resident set size of this process now (MB)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 1e6


def protocol_text(hours: float) -> str:
    hold = hours * 3600 / 2
    return f"""name: soak
hardware:
  sensors: {{url: "fsrsim://rig", rate_hz: 200}}
rate_hz: {RATE_HZ}
phases:
  - {{kind: step, levels: [8000, 15000], hold_s: {hold:.3f}, repeats: 1, rest_s: 0.5}}
"""


@dataclass
class SoakResult:
    """What the soak saw."""

    hours: float
    ticks: int  # loop ticks in all
    logged: int  # ticks written by trial writers (their own count)
    rows_on_disk: int
    missing_ticks: int  # steps of t that are not exactly one period
    rss_mb: list[tuple[float, float]] = field(default_factory=list)  # (simulated s, MB)
    wall_s: float = 0.0
    status: str = ""
    lateness_kept: int = 0  # samples the loop's lateness record holds at the end
    lateness_stride: int = 1

    @property
    def growth_mb_per_hour(self) -> float:
        """RSS growth per simulated hour after the warm-up (WARMUP_S: the driver's bounded
        sample history fills in 41 s at 200 Hz) to the end."""
        warm = [p for p in self.rss_mb if p[0] >= WARMUP_S] or self.rss_mb[-2:]
        (t0, m0), (t1, m1) = warm[0], self.rss_mb[-1]
        return (m1 - m0) / max((t1 - t0) / 3600, 1e-9)


class _Sampler(SimulatedOperator):
    """The simulated operator, plus an RSS sample every ``every_s`` simulated seconds."""

    def __init__(self, participant, every_s: float, out: list) -> None:
        super().__init__(participant)
        self.every_s = every_s
        self.out = out
        self.next_t = 0.0
        self.writers: list = []
        self.stats = None

    def on_tick(self, orch, rec) -> None:
        t = rec.inputs.t
        self.stats = orch.loop.stats
        if t >= self.next_t:
            self.out.append((t, rss_mb()))
            self.next_t = t + self.every_s
        if orch.writer is not None and (not self.writers or self.writers[-1] is not orch.writer):
            self.writers.append(orch.writer)
        super().on_tick(orch, rec)


def soak(hours: float, root: Path, samples: int = 10) -> SoakResult:
    """Run the soak session in ``root``."""
    path = root / "soak.yaml"
    path.write_text(protocol_text(hours))
    clock = VirtualClock()
    prepared = prepare_new(path, "SOAK1", root / "sessions", clock, mode="dry-run")
    profile = population.draw("SOAK1", sim_participant_seed("SOAK1", 0))
    person = SimulatedParticipant(profile)
    world = SimWorld(clock, person, channels=3)
    name = unique_rig_name()
    world.register(name)
    hand = SoftHand(f"qbsim://{name}?id=1", clock=clock)
    board = FsrBoard(f"fsrsim://{name}?rate=200", clock=clock, rate_hz=200)
    rss: list[tuple[float, float]] = [(0.0, rss_mb())]
    agent = _Sampler(person, hours * 3600 / samples, rss)
    start = time.perf_counter()
    try:
        outcome = execute(prepared, clock=clock, hand=hand, board=board,
                          sessions_root=root / "sessions", inputs=OperatorInput(), agent=agent)
    finally:
        registry.unregister(name)
    wall = time.perf_counter() - start
    rss.append((clock.now(), rss_mb()))
    rows = missing = 0
    period = 1.0 / RATE_HZ
    for csv_path in sorted(Path(prepared.session.path).glob("[0-9][0-9]-*.csv")):
        with csv_path.open(newline="") as f:
            reader = csv.reader(f)
            col = next(reader).index("t")
            last = None
            for row in reader:
                rows += 1
                t = float(row[col])
                if last is not None and abs(t - last - period) > 1e-6:
                    missing += 1
                last = t
    logged = sum(w.rows for w in agent.writers)
    ticks = int(prepared.session.manifest.get("ticks") or 0) or _ticks(prepared.session.path)
    st = agent.stats
    return SoakResult(hours, ticks, logged, rows, missing, rss, wall, outcome.status,
                      len(st.lateness_s), st.lateness_stride)


def _ticks(session: Path) -> int:
    import json

    for line in reversed((Path(session) / "journal.jsonl").read_text().splitlines()):
        event = json.loads(line)
        if event["event"] == "run_ended":
            return int(event["ticks"])
    return 0


def main() -> int:
    urls.register()  # the emulated ports below (qbsim://, fsrsim://, fault://)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=0.05, help="simulated hours (default 0.05)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        r = soak(args.hours, Path(tmp))
    sim_s = r.hours * 3600
    print(f"soak: {r.hours:g} simulated h at {RATE_HZ} Hz, {r.ticks} ticks in {r.wall_s:.1f} s "
          f"wall ({sim_s / r.wall_s:.1f}x simulated/wall); status {r.status}")
    print("  RSS MB: " + ", ".join(f"{t / 60:.0f} min {m:.1f}" for t, m in r.rss_mb))
    print(f"  RSS start {r.rss_mb[0][1]:.1f} MB (after setup {r.rss_mb[1][1]:.1f}), end "
          f"{r.rss_mb[-1][1]:.1f} MB; growth after the first {WARMUP_S:.0f} s "
          f"{r.growth_mb_per_hour:+.2f} MB per simulated hour")
    print(f"  rows: logged {r.logged}, on disk {r.rows_on_disk}, ticks not one period apart "
          f"{r.missing_ticks}; loop ticks {r.ticks} (the rest at q_ref 0 between trials)")
    ok = r.logged == r.rows_on_disk and r.missing_ticks == 0 and r.status == "completed"
    print("  every row accounted for" if ok else "  ROWS MISSING or run not completed")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
