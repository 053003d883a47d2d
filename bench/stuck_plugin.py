"""Ctrl-C and SIGTERM with plug-in code stuck in the loop's thread, measured: the time from
the signal to the end of the process, against the same signal in a run whose code is not
stuck (the baseline, measured in the same run).

    python bench/stuck_plugin.py              # 3 signals per case (about 2 minutes)
    python bench/stuck_plugin.py --repeats 10

Each measurement is one ``handshake dry-run`` in its own process with a hostile controller
(tests/data/plugins/hostile_controller.py, installed as a plug-in) whose ``step`` never
returns: ``spins`` (a pure-Python loop) or ``blocks`` (``time.sleep``, a C call that holds the
thread). The protocol's call bound is 1 s, so it is the signal, not the tick watchdog, that
ends the run. The controller writes a mark file when it gets stuck; the bench sends the
signal as soon as it sees it. Baseline: the same signal to a dry run of the shipped
user_study half a second into its first trial. Target: every case under 1 s.
"""

from __future__ import annotations

import argparse
import glob
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.plugin_dists import make_dist  # noqa: E402 - the checkout's own helper

PROTOCOL = """\
name: stuck
safety: {{sensor_watchdog_s: 1}}
controllers:
  H: {{type: hostile, behaviour: {behaviour}}}
phases:
  - {{kind: calibrate_q0, mode: hand_size, hand_size: 3}}
  - {{kind: user_study, controllers: [H], repetitions: 1, order: fixed, max_trial_s: 30}}
"""


def _env(site: Path | None, mark: Path | None = None) -> dict[str, str]:
    path = [str(ROOT), str(ROOT / "examples" / "force_matching")]
    if site is not None:
        path.insert(0, str(site))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
    if mark is not None:
        env["HOSTILE_MARK"] = str(mark)
    return env


def _signal_to_exit(args: list[str], env: dict[str, str], ready: object, signum: int) -> float:
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator", *args], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not ready() and proc.poll() is None and time.monotonic() < deadline:  # type: ignore[operator]
        time.sleep(0.002)
    sent = time.monotonic()
    proc.send_signal(signum)
    proc.wait(timeout=60)
    return time.monotonic() - sent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    opts = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="stuck-plugin-"))
    site = make_dist(tmp / "site", "hostile-lab",
                     {"handshake.controllers": {"hostile": "hostile_controller:HOSTILE"}},
                     {"hostile_controller.py": (ROOT / "tests" / "data" / "plugins" /
                                                "hostile_controller.py").read_text()})
    results: dict[str, list[float]] = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        name = signal.Signals(signum).name
        base = results.setdefault(f"{name} baseline (nothing stuck, --realtime)", [])
        for k in range(opts.repeats):
            sessions = tmp / f"base-{name}-{k}"

            def started(s: Path = sessions) -> bool:
                found = glob.glob(str(s / "*" / "*" / "journal.jsonl"))
                if found and "trial_started" in Path(found[0]).read_text():
                    time.sleep(0.5)
                    return True
                return False

            base.append(_signal_to_exit(["dry-run", "user_study", "--sessions", str(sessions),
                                         "--quiet", "--realtime"], _env(None), started, signum))
        for behaviour in ("spins", "blocks"):
            for realtime in (False, True):
                label = f"{name} {behaviour} ({'--realtime' if realtime else 'virtual clock'})"
                got = results.setdefault(label, [])
                protocol = tmp / f"{behaviour}.yaml"
                protocol.write_text(PROTOCOL.format(behaviour=behaviour))
                for k in range(opts.repeats):
                    mark = tmp / f"mark-{name}-{behaviour}-{realtime}-{k}"
                    args = ["dry-run", str(protocol), "--sessions", str(tmp / "s"), "--quiet"]
                    got.append(_signal_to_exit(args + (["--realtime"] if realtime else []),
                                               _env(site, mark), mark.exists, signum))
    baseline = max(statistics.median(v) for k, v in results.items() if "baseline" in k)
    worst = 0.0
    print(f"{'case':<42} {'median s':>9} {'max s':>7} {'x baseline':>10}")
    for label, values in results.items():
        med = statistics.median(values)
        worst = max(worst, max(values)) if "baseline" not in label else worst
        print(f"{label:<42} {med:>9.3f} {max(values):>7.3f} {med / baseline:>10.2f}")
    print(f"worst stuck case: {worst:.3f} s (target: under 1 s) -> "
          f"{'met' if worst < 1.0 else 'NOT met'}")
    return 0 if worst < 1.0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
