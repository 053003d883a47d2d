"""The guardian, measured (docs/safety.md, "The guardian"): SIGKILL at random moments of
real-clock runs, and long runs on a loaded machine that must never trip it falsely.

    python bench/guardian.py --kills 100             # 100 SIGKILLs (about 15 min)
    python bench/guardian.py --soak-min 30 --load 2  # a 30-minute run next to 2 CPU hogs
    python bench/guardian.py --soak-min 30 --load 2 --rt 80

``--kills N``: each kill is one ``handshake run`` of a step protocol in a pseudo-terminal
(the checklist confirmed, the trial started with Enter, as an operator does) against
``handshake emulate qb-hand --wiretap`` and ``handshake emulate fsr-board``, each in its own
process. At a random moment 0.3-3 s into the closed holds the bench SIGKILLs the run's
process and takes, from the hand emulator's wire tap, the time from the kill to the first
open command (SET_INPUTS 0) on the wire. Printed: opened / kills, latency p50, p99, max, and
the bare pty round trip measured in the same run as the floor. Targets (default 0.150 s
bound): every kill opened, max <= 200 ms.

``--soak-min M``: ``handshake dry-run --realtime`` of an M-minute step trial (wall clock,
the guardian at its protocol bound) with ``--load N`` hogs and, with ``--rt PRIO``, the loop
SCHED_FIFO. Printed: how the run ended, whether the guardian acted (guardian.json), the
longest heartbeat gap the run saw against the bound, and late ticks. Target: 0 false trips.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pexpect
from _load import add_load_argument, cpu_load
from _pty import Emulator, PtyRoundTrip

from hardware.qb import codec
from hardware.qb.wiretap import read_tap

OPEN_FRAME = codec.set_inputs(0, 0, 1)
TARGET_MAX_S = 0.200
KILL_PROTOCOL = """name: guardian_kill
phases:
  - {kind: step, levels: [8000, 15000], hold_s: 2.0, repeats: 1, rest_s: 0.2}
"""


def soak_protocol(minutes: float) -> str:
    """One step trial holding two closures for ``minutes`` in all."""
    hold = minutes * 60 / 2
    return f"""name: guardian_soak
phases:
  - {{kind: step, levels: [8000, 15000], hold_s: {hold:.1f}, repeats: 1, rest_s: 0.5}}
"""


def _refs(tap: Path) -> list[tuple[int, int]]:
    return [(ns, struct.unpack(">h", f[5:7])[0]) for ns, f in read_tap(tap)
            if len(f) == 10 and f[4] == codec.CMD_SET_INPUTS]


def _pump(child: pexpect.spawn, seconds: float) -> str:
    try:
        return str(child.read_nonblocking(65536, timeout=seconds))
    except (pexpect.TIMEOUT, pexpect.EOF):
        return ""


def _wait(child: pexpect.spawn, done, what: str, timeout_s: float = 60.0) -> str:
    seen = ""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        seen += _pump(child, 0.03)
        if done(seen):
            return seen
    raise RuntimeError(f"timed out waiting for {what}; the terminal showed: {seen[-400:]!r}")


def one_kill(work: Path, rng: random.Random) -> float | None:
    """One run killed at a random moment of its closed holds; kill -> open on the wire (s),
    or None when no open command came within 2 s."""
    work.mkdir(parents=True)
    tap = work / "hand.tap"
    protocol = work / "protocol.yaml"
    protocol.write_text(KILL_PROTOCOL)
    with Emulator("qb-hand", "--wiretap", str(tap)) as hand, Emulator("fsr-board") as board:
        cmd = ["handshake", "run", str(protocol), "--participant", "P01", "--hand", hand,
               "--sensors", board, "--sessions", str(work / "sessions"), "--force"]
        child = pexpect.spawn(cmd[0], cmd[1:], cwd=str(work), encoding="utf-8",
                              codec_errors="replace", dimensions=(24, 80),
                              env={**os.environ, "TERM": "xterm-256color"})
        try:
            seen = _wait(child, lambda s: "[1/" in s, "the checklist")
            items = int(seen.split("[1/", 1)[1].split("]", 1)[0])
            child.send("y")
            for n in range(2, items + 1):
                _wait(child, lambda s, n=n: f"[{n}/{items}]" in s, f"checklist item {n}")
                child.send("y")
            _wait(child, lambda s: "start the trial" in s, "the trial's ready")
            child.send("\r")
            _wait(child, lambda s: any(q > 0 for _, q in _refs(tap)), "a closure on the wire")
            end = time.monotonic() + rng.uniform(0.3, 3.0)
            while time.monotonic() < end:
                _pump(child, 0.02)
            t_kill = time.monotonic_ns()
            os.kill(child.pid, signal.SIGKILL)
            time.sleep(2.0)  # the guardian's burst, then it lets the port go
        finally:
            child.terminate(force=True)
    for ns, frame in read_tap(tap):
        if ns >= t_kill and frame == OPEN_FRAME:
            return (ns - t_kill) / 1e9
    return None


def kills(n: int, seed: int) -> int:
    rng = random.Random(seed)
    floor = PtyRoundTrip()
    try:
        base = np.array([floor.once_ns() for _ in range(2000)]) / 1e9
    finally:
        floor.close()
    lat: list[float] = []
    missed = 0
    with tempfile.TemporaryDirectory(prefix="guardian-kill-") as tmp:
        for k in range(n):
            got = one_kill(Path(tmp) / f"k{k:03d}", rng)
            if got is None:
                missed += 1
            else:
                lat.append(got)
            done = f"{np.max(lat) * 1e3:.1f} ms max so far" if lat else "none opened yet"
            print(f"\rkill {k + 1}/{n}: {done}", end="", flush=True, file=sys.stderr)
    print(file=sys.stderr)
    arr = np.array(lat)
    print("SIGKILL at random moments of real-clock runs (emulators in their own processes)")
    print(f"  opened: {len(lat)}/{n}")
    if len(arr):
        p50, p99, mx = (float(np.percentile(arr, 50)), float(np.percentile(arr, 99)),
                        float(arr.max()))
        print(f"  kill -> open on the wire: p50 {p50 * 1e3:.2f} ms, p99 {p99 * 1e3:.2f} ms, "
              f"max {mx * 1e3:.2f} ms (target: max <= {TARGET_MAX_S * 1e3:.0f} ms)")
        print(f"  bare pty round trip (the floor), same run: p99 "
              f"{np.percentile(base, 99) * 1e6:.0f} us; max/floor p99 ratio "
              f"{mx / float(np.percentile(base, 99)):.0f}x")
    ok = missed == 0 and len(arr) > 0 and float(arr.max()) <= TARGET_MAX_S
    print("  PASS" if ok else "  FAIL")
    return 0 if ok else 1


def soak(minutes: float, load: int, rt: int | None) -> int:
    with tempfile.TemporaryDirectory(prefix="guardian-soak-") as tmp:
        work = Path(tmp)
        protocol = work / "soak.yaml"
        protocol.write_text(soak_protocol(minutes))
        cmd = [sys.executable, "-m", "orchestrator", "dry-run", str(protocol), "--realtime",
               "--skip-checklist", "--quiet", "--participant", "P01", "--sessions",
               str(work / "sessions")] + (["--rt", str(rt)] if rt else [])
        t0 = time.monotonic()
        with cpu_load(load):
            proc = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True,
                                  text=True)
        wall = time.monotonic() - t0
        folder = next(iter((work / "sessions").glob("*/*/manifest.json"))).parent
        manifest = json.loads((folder / "manifest.json").read_text())
        events = [json.loads(line) for line in (folder / "journal.jsonl").read_text()
                  .splitlines() if line.strip()]
        acted = (folder / "guardian.json").exists()
        record = (folder / "guardian.json").read_text() if acted else ""
        if acted:  # keep the evidence: the bench's folder is temporary
            import shutil

            kept = Path(tempfile.gettempdir()) / f"guardian-soak-failed-{os.getpid()}"
            shutil.copytree(folder, kept)
            print(f"  the session is kept in {kept}")
        gaps = [e["max_heartbeat_gap_ms"] for e in events if e["event"] == "guardian_disarmed"]
        bound = [e["timeout_s"] for e in events if e["event"] == "guardian_started"]
        ended = [e for e in events if e["event"] == "run_ended"]
    print(f"real-clock soak: {minutes:g} min step trial, --load {load}"
          + (f", --rt {rt}" if rt else ", no --rt") + f" ({wall / 60:.1f} min wall)")
    print(f"  run: exit {proc.returncode}, {manifest['status']} ({manifest.get('reason')})")
    if ended:
        print(f"  ticks {ended[-1]['ticks']}, late ticks {ended[-1]['late_ticks']}")
    print(f"  guardian bound {bound[0] * 1e3 if bound else float('nan'):.0f} ms; longest "
          f"heartbeat gap {gaps[0] if gaps else float('nan'):.1f} ms")
    print(f"  false guardian trips: {int(acted)}")
    if acted:
        print(f"  guardian.json: {record}")
    if proc.returncode != 0:
        print(proc.stderr[-800:], file=sys.stderr)
    ok = not acted and manifest["status"] == "completed"
    print("  PASS" if ok else "  FAIL")
    return 0 if ok else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kills", type=int, default=0, help="SIGKILL this many runs")
    parser.add_argument("--soak-min", type=float, default=0.0,
                        help="one real-clock run of this many minutes")
    parser.add_argument("--rt", type=int, default=None, metavar="PRIO",
                        help="the soak's loop SCHED_FIFO at PRIO")
    parser.add_argument("--seed", type=int, default=1)
    add_load_argument(parser)
    args = parser.parse_args()
    if not args.kills and not args.soak_min:
        args.kills = 10
    code = 0
    if args.kills:
        with cpu_load(args.load):
            code |= kills(args.kills, args.seed)
    if args.soak_min:
        code |= soak(args.soak_min, args.load, args.rt)
    return code


if __name__ == "__main__":
    sys.exit(main())
