"""How often a client that closes an emulator's port and opens it again at once gets in, with
its settings untouched: as root and as an unprivileged user.

    python bench/pty_reopen.py [--reopens 200] [--runs 3] [--device qb-hand]

Each run starts ``handshake emulate`` (as the client's user) and runs bench/reopen_client.py
against it, on the printed pty and on ``--link`` (a fresh pty per client): qbAPI's way of
opening (TIOCEXCL, raw, VMIN = VTIME = 0), a ping, close, reopen with no pause,
``--reopens`` times. Printed per user and way in: the immediate reopens that got in, those
refused with EBUSY, the connections whose settings were untouched, and whether the port still
held the client's settings after the emulator had seen the last close. Baseline in the same
run: the same client waiting 10 ms between close and reopen (the emulator has long cleared the
exclusive flag by then); the ratio is immediate successes over paused successes.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _pty import ROOT, Emulator, unprivileged_prefix  # noqa: E402

CLIENT = ROOT / "bench" / "reopen_client.py"


def measure(prefix: list[str], device: str, reopens: int, pause_ms: float,
            link: str | None = None) -> dict:
    """One emulator, one client run (on the printed pty, or on ``--link``): the client's
    JSON line."""
    with Emulator(device, *(["--link", link] if link else []), prefix=prefix) as port:
        done = subprocess.run([*prefix, sys.executable, str(CLIENT), link or port,
                               str(reopens), "--pause-ms", str(pause_ms)], capture_output=True,
                              text=True, timeout=300, cwd="/",
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    if done.returncode != 0:
        raise RuntimeError(f"reopen client failed: {done.stderr.strip()[-300:]}")
    return json.loads(done.stdout)


def after(result: dict, link: str | None) -> str:
    """What the port held once the emulator had seen the last close."""
    if link:
        return "a fresh pty (its own settings)"
    return "kept" if result["final_settings_untouched"] else "RESET"


def main() -> int:
    """Command line: see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--reopens", type=int, default=200)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--device", default="qb-hand", choices=("qb-hand",))
    args = parser.parse_args()
    users: list[tuple[str, list[str]]] = []
    if os.geteuid() == 0:
        users.append(("root", []))
    prefix, why = unprivileged_prefix()
    if prefix is None:
        print(f"unprivileged: skipped ({why})")
    else:
        users.append(("unprivileged", prefix))
    folder = tempfile.mkdtemp(prefix="pty-reopen-")
    os.chmod(folder, 0o777)  # the unprivileged emulator makes its link here
    link = os.path.join(folder, "ttyUSB-hand")
    rows = [(f"{name} client{where}", user_prefix, path) for name, user_prefix in users
            for where, path in (("", None), (", --link", link))]
    for name, user_prefix, path in rows:
        for run in range(1, args.runs + 1):
            now = measure(user_prefix, args.device, args.reopens, 0.0, path)
            paused = measure(user_prefix, args.device, args.reopens, 10.0, path)
            ratio = now["opened"] / max(1, paused["opened"])
            print(f"{name}, run {run}: immediate reopens in {now['opened']}/{now['tries']}"
                  f" (EBUSY {now['busy']}), answered {now['answered']}, settings untouched "
                  f"{now['settings_untouched']}/{now['opened']}, after the last close "
                  f"{after(now, path)}; baseline "
                  f"(10 ms pause) in {paused['opened']}/{paused['tries']}; ratio {ratio:.3f}")
    os.rmdir(folder)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
