"""Where a frame's one-way delay goes, emulator to driver over a real pty (a diagnostic).

    python bench/clock_split.py [--seconds 12] [--reader driver|select|spin] [--usb-delay-ms 3]

``handshake emulate fsr-board``'s code runs in a child process with its ``_send_at`` and its
pty writes watched (nothing of this is in the shipped path); the host reads the pty with the
real driver (``driver``), a bare select-then-read loop (``select``) or a busy non-blocking
read loop (``spin``: no wake-up at all). Both processes stamp with CLOCK_MONOTONIC, so every
frame's delay splits into: the random USB delay the emulator drew, the emulator's lateness
from the instant the frame was due on the wire to its ``write()``, the write itself, and the
pty's transfer with the reader's wake-up (write to the reader's stamp). Per second, the frame
of least delay (the one the lower envelope rests on) is shown with its parts: how much that
floor wanders, and which part wanders.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import statistics
import subprocess
import sys
import termios
import time
import tty
from pathlib import Path
from typing import Any

DRIFT_PPM = 200.0


def child(log: str, usb_delay_ms: float, seed: int) -> int:
    """The emulator of ``handshake emulate fsr-board``, watched."""
    import hardware.fsr.emulator as em
    from hardware.clock import MonotonicClock
    from hardware.fsr import codec

    clock = MonotonicClock()
    sends: list[tuple[int, float, int, int]] = []
    writes: list[tuple[float, float, list[tuple[int, int, int]]]] = []
    original = em.FsrBoardEmulator._send_at

    def send_at(self: Any, data: bytes, t: float, sample: Any = None) -> None:
        original(self, data, t, sample)
        frame = codec.FrameDecoder().feed(data)[0]
        if type(frame) is codec.DataFrame:  # the samples' split; beacons go the same way
            sends.append((frame.seq, self._in_flight[-1][0] + clock._t0, len(data), frame.t_us))

    decoder = codec.FrameDecoder()

    class Os:
        def __getattr__(self, name: str) -> Any:
            return getattr(os, name)

        def write(self, fd: int, data: bytes) -> int:
            t0 = time.perf_counter()
            n = os.write(fd, data)
            t1 = time.perf_counter()
            stamps = [(f.seq, f.t_us, len(codec.encode_data(f.seq, f.t_us, f.raw)))
                      for f in decoder.feed(bytes(data[:n])) if type(f) is codec.DataFrame]
            writes.append((t0, t1, stamps))
            return n

    em.FsrBoardEmulator._send_at = send_at  # type: ignore[method-assign]
    em.os = Os()  # type: ignore[assignment]
    rc = em.serve_pty(100, (1, 2, 3), clock=clock, drift_ppm=DRIFT_PPM,
                      usb_delay_s=usb_delay_ms / 1e3, seed=seed)
    Path(log).write_text(json.dumps({"sends": sends, "writes": writes}))
    return rc


def read_host(path: str, reader: str, seconds: float, fifo: bool = False
              ) -> list[tuple[int, float]]:
    """(seq, host stamp) of every frame read for ``seconds`` (``fifo``: the reading thread at
    SCHED_FIFO 10)."""
    from hardware.fsr import codec

    if reader == "driver":
        from hardware.clock import MonotonicClock
        from hardware.fsr.driver import FsrBoard

        clock = MonotonicClock()
        board = FsrBoard(path, clock=clock, history=100_000)
        board.connect()
        if fifo and board.reader_thread is not None:
            os.sched_setscheduler(board.reader_thread.native_id, os.SCHED_FIFO,
                                  os.sched_param(10))
        clock.sleep_until(clock.now() + seconds)
        samples = board.drain()
        board.close()
        return [(s.seq, s.host_time + clock._t0) for s in samples]
    if fifo:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    tty.setraw(fd)
    termios.tcflush(fd, termios.TCIFLUSH)
    decoder = codec.FrameDecoder()
    out: list[tuple[int, float]] = []
    end = time.perf_counter() + seconds + 0.2
    while time.perf_counter() < end:
        if reader == "select" and not select.select([fd], [], [], 0.05)[0]:
            continue
        try:
            data = os.read(fd, 4096)
        except BlockingIOError:
            continue
        now = time.perf_counter()
        out += [(f.seq, now) for f in decoder.feed(data) if type(f) is codec.DataFrame]
    os.close(fd)
    return out


def split(log: dict[str, Any], host: list[tuple[int, float]], boot: float) -> dict[str, Any]:
    rate = 1.0 + DRIFT_PPM * 1e-6
    # the send log's arrival is the planned one; the frame as written may carry a later stamp
    # (stamp_on_send), and its planned arrival then moves with it
    usb = {seq: t - boot - t_us * 1e-6 / rate - n * 10 / 115200
           for seq, t, n, t_us in log["sends"]}
    write = {seq: (t0, t1, t_us, n) for t0, t1, stamps in log["writes"]
             for seq, t_us, n in stamps}
    rows = []
    for seq, h in host:
        if seq not in usb or seq not in write:
            continue
        t0, t1, t_us, n = write[seq]
        truth = boot + t_us * 1e-6 / rate
        wire = n * 10 / 115200
        planned = truth + wire + usb[seq]
        rows.append({"sec": int(truth - boot), "usb": usb[seq],
                     "emu_late": t0 - planned, "write": t1 - t0, "pty_wake": h - t1,
                     "floor": h - wire - truth})
    rows = rows[100:]  # the first second: the port still being configured
    per_s: dict[int, dict[str, float]] = {}
    for r in rows:
        best = per_s.get(r["sec"])
        if best is None or r["floor"] < best["floor"]:
            per_s[r["sec"]] = r
    return {"rows": rows, "per_s": per_s}


def ms(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] * 1e3


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=12.0)
    parser.add_argument("--reader", choices=("driver", "select", "spin"), default="driver")
    parser.add_argument("--usb-delay-ms", type=float, default=3.0)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--fifo", action="store_true", help="the reader at SCHED_FIFO 10")
    parser.add_argument("--emulator-cpu", type=int, help="pin the emulator to this CPU")
    parser.add_argument("--host-cpu", type=int, help="pin the reader to this CPU")
    parser.add_argument("--child", metavar="LOG", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        if args.emulator_cpu is not None:
            os.sched_setaffinity(0, {args.emulator_cpu})
        return child(args.child, args.usb_delay_ms, args.seed)
    if args.host_cpu is not None:
        os.sched_setaffinity(0, {args.host_cpu})
    log_path = f"/tmp/clock_split_{os.getpid()}.json"
    proc = subprocess.Popen([sys.executable, __file__, "--child", log_path, "--usb-delay-ms",
                             str(args.usb_delay_ms), "--seed", str(args.seed)]
                            + ([] if args.emulator_cpu is None
                               else ["--emulator-cpu", str(args.emulator_cpu)]),
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    path = proc.stdout.readline().strip()
    import threading

    boot_box: list[float] = []

    def boot_reader() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            if line.startswith("boot "):
                boot_box.append(float(line.split()[1]))

    threading.Thread(target=boot_reader, daemon=True).start()
    host = read_host(path, args.reader, args.seconds, args.fifo)
    proc.send_signal(signal.SIGTERM)
    proc.wait(5)
    log = json.loads(Path(log_path).read_text())
    os.unlink(log_path)
    result = split(log, host, boot_box[-1])
    rows, per_s = result["rows"], result["per_s"]
    policy = " SCHED_FIFO" if args.fifo else ""
    print(f"reader {args.reader}{policy}, load {os.getloadavg()[0]:.2f}, {len(rows)} frames")
    for key in ("emu_late", "write", "pty_wake"):
        xs = [r[key] for r in rows]
        print(f"  {key:9s} all frames: median {ms(xs, 0.5):.3f}  p90 {ms(xs, 0.9):.3f}  "
              f"p99 {ms(xs, 0.99):.3f}  max {ms(xs, 1.0):.3f} ms")
    path_l = [r["emu_late"] + r["write"] + r["pty_wake"] for r in rows]
    print(f"  path (all but the USB delay): p1 {ms(path_l, 0.01):.3f}  p10 {ms(path_l, 0.1):.3f}"
          f"  p50 {ms(path_l, 0.5):.3f}  sd of the lower half "
          f"{statistics.pstdev(sorted(path_l)[:len(path_l) // 2]) * 1e3:.3f} ms")
    print("  per second, the frame of least delay (the envelope's floor), ms:")
    print("   s   floor    usb  emu_late  write  pty_wake")
    for sec in sorted(per_s):
        r = per_s[sec]
        print(f"  {sec:2d} {r['floor'] * 1e3:7.3f} {r['usb'] * 1e3:6.3f} "
              f"{r['emu_late'] * 1e3:8.3f} {r['write'] * 1e3:6.3f} {r['pty_wake'] * 1e3:8.3f}")
    floors = [r["floor"] for r in per_s.values()]
    print(f"  floor wander: {(max(floors) - min(floors)) * 1e3:.3f} ms "
          f"(sd {statistics.pstdev(floors) * 1e3:.3f})")
    for key in ("emu_late", "pty_wake"):
        xs = [r[key] for r in per_s.values()]
        print(f"  {key} of those frames: {min(xs) * 1e3:.3f}..{max(xs) * 1e3:.3f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
