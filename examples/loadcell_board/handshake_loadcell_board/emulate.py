"""The load-cell board in a process of its own, on a pseudo-terminal.

    python -m handshake_loadcell_board.emulate [--force-n 2.5] [--rate 80] [--seed 0]

prints the pty's path as its first line on stdout, then serves the board there until SIGINT or
SIGTERM: the same bytes as the sketch, from the same emulator as ``loadcellsim://``. Like an
Uno, the board resets whenever a host opens the port (its banner comes ``--boot-delay-s``
later) and is silent while nobody has the port open. This is the kind's ``Emulator.command``,
so ``handshake emulate loadcell_board`` runs it too.
"""

from __future__ import annotations

import argparse
import math
import os
import select
import signal
import sys
import threading
import tty
from collections.abc import Sequence
from typing import TextIO

from handshake_loadcell_board.emulator import RATES_HZ, LoadCellEmulator
from handshake_loadcell_board.wall_clock import WallClock

BACKLOG = 4096  # bytes kept for a host that stopped reading; older ones are lost


def parser() -> argparse.ArgumentParser:
    """The command line of ``python -m handshake_loadcell_board.emulate``."""
    p = argparse.ArgumentParser(prog="python -m handshake_loadcell_board.emulate",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--force-n", type=float, default=0.0,
                   help="the force on the cell in newtons (default 0)")
    p.add_argument("--wave-n", type=float, default=0.0,
                   help="add a 0.5 Hz sine of this amplitude, so the reading moves (newtons)")
    p.add_argument("--rate", type=int, choices=RATES_HZ, default=80,
                   help="the HX711's sample rate (its RATE pin), Hz")
    p.add_argument("--noise-mn", type=float, default=None,
                   help="rms noise in millinewtons (default: the HX711's at the rate)")
    p.add_argument("--seed", type=int, default=0, help="the noise generator's seed")
    p.add_argument("--drift-ppm", type=float, default=0.0,
                   help="how fast the board's clock runs against the host's, ppm")
    p.add_argument("--no-amplifier", action="store_true",
                   help="a board whose HX711 is unplugged: fault frames, no samples")
    p.add_argument("--boot-delay-s", type=float, default=0.1,
                   help="from a host opening the port to the banner (an Uno: ~1.5 s)")
    return p


def serve(board: LoadCellEmulator, clock: WallClock, boot_delay_s: float,
          out: TextIO) -> int:
    """Serve ``board`` on a new pty until SIGINT/SIGTERM; its path is the first line on
    ``out``."""
    master, slave = os.openpty()
    tty.setraw(slave)  # the host's pyserial sets raw mode too; no echo before it opens
    path = os.ttyname(slave)
    os.close(slave)  # with no slave open the master reports a hang-up: "no host"
    os.set_blocking(master, False)
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    print(path, file=out, flush=True)
    poller = select.poll()
    poller.register(master, select.POLLIN)
    pending, host_open, boot_at = b"", False, None
    try:
        while not stop.is_set():
            events = dict(poller.poll(0)).get(master, 0)
            now = clock.now()
            if events & select.POLLHUP:  # nobody has the port open
                host_open, boot_at, pending = False, None, b""
                clock.sleep_until(now + 0.01)
                continue
            if not host_open:  # a host opened the port: the Uno resets
                host_open, boot_at = True, now + boot_delay_s
            if boot_at is not None:
                if now < boot_at:
                    clock.sleep_until(min(boot_at, now + 0.01))
                    continue
                board.reset()
                boot_at = None
            if events & select.POLLIN:
                try:
                    board.write(os.read(master, 4096))
                except OSError:
                    continue
            pending += board.read(1 << 16)
            if pending:
                try:
                    pending = pending[os.write(master, pending):]
                except BlockingIOError:
                    pass
                except OSError:
                    continue
                pending = pending[-BACKLOG:]
            wait = max(0.0, min(0.05, board.next_frame_time() - clock.now()))
            if wait > 0:
                poller.poll(wait * 1000)
    finally:
        os.close(master)
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the command line and serve the board."""
    given = list(sys.argv[1:] if argv is None else argv)
    if given[:1] == ["--"]:  # `handshake emulate loadcell_board -- --force-n 2` passes it on
        given = given[1:]
    args = parser().parse_args(given)
    clock = WallClock()
    base, wave = float(args.force_n), float(args.wave_n)

    def force_n(t: float) -> float:
        return base + wave * math.sin(math.pi * t)

    try:
        board = LoadCellEmulator(force_n, clock, args.rate, noise_mn=args.noise_mn,
                                 seed=args.seed, drift_ppm=args.drift_ppm,
                                 amplifier=not args.no_amplifier)
    except ValueError as exc:
        print(f"loadcell_board emulator: {exc}", file=sys.stderr)
        return 2
    return serve(board, clock, args.boot_delay_s, sys.stdout)


if __name__ == "__main__":
    sys.exit(main())
