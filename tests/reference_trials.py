"""Reference trial files: the SHA-256 of every trial CSV the shipped protocols write in a dry run
for one participant and seed, so a refactor can prove that it changed no byte of the data.

``python -m tests.reference_trials --write`` refreshes ``tests/data/reference_trials.json``
(do that only in a commit of its own that says why the data changed);
``tests/test_reference_trials.py`` dry-runs the same protocols and compares.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "data" / "reference_trials.json"
PARTICIPANT = "ref01"
SEED = 7
# calibrate_q0 first: the protocols that run controllers read the participant's stored q0
PROTOCOLS = ("calibrate_q0", "step", "pseudorandom", "delay_preference", "fsr_calibration",
             "user_study", "full_study")


# The answers were one responses.csv per session until each questionnaire phase got its own
# responses-<phase>.csv with the same columns. A protocol with one questionnaire phase writes
# the same bytes under the new name, so its digest is still kept under the old one: the
# reference stays the proof that the answers did not change.
ANSWERS_KEY = "responses.csv"


def _responses_digest(path: Path) -> str:
    """A responses file without its wall-clock column (the only field a rerun may change)."""
    rows = list(csv.reader(io.StringIO(path.read_text(encoding="utf-8"))))
    keep = [i for i, name in enumerate(rows[0]) if name != "time_utc"] if rows else []
    text = "\n".join(",".join(r[i] for i in keep) for r in rows)
    return hashlib.sha256(text.encode()).hexdigest()


def digests(sessions_root: Path) -> dict[str, dict[str, str]]:
    """Dry-run every shipped protocol into ``sessions_root``; per protocol, file -> SHA-256."""
    out: dict[str, dict[str, str]] = {}
    for name in PROTOCOLS:
        proc = subprocess.run(
            [sys.executable, "-m", "orchestrator", "dry-run", str(ROOT / "protocols" /
             f"{name}.yaml"), "--participant", PARTICIPANT, "--seed", str(SEED), "--sessions",
             str(sessions_root), "--quiet"],
            capture_output=True, text=True, check=False, cwd=ROOT,
        )
        if proc.returncode != 0:
            raise RuntimeError(f"dry run of {name} failed ({proc.returncode}): {proc.stderr}")
        session = Path(proc.stdout.strip().splitlines()[-1])
        files: dict[str, str] = {}
        answers = sorted(session.glob("responses*.csv"))
        for f in sorted(session.glob("*.csv")):
            if f in answers:
                files[ANSWERS_KEY if len(answers) == 1 else f.name] = _responses_digest(f)
            else:
                files[f.name] = hashlib.sha256(f.read_bytes()).hexdigest()
        out[name] = files
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="refresh the reference file")
    parser.add_argument("--sessions", type=Path, required=True, help="a fresh folder to use")
    args = parser.parse_args()
    found = digests(args.sessions)
    if args.write:
        REFERENCE.write_text(json.dumps({"participant": PARTICIPANT, "seed": SEED,
                                         "protocols": found}, indent=1) + "\n")
        print(f"wrote {REFERENCE}")
        return 0
    want = json.loads(REFERENCE.read_text())["protocols"]
    bad = [f"{p}/{f}" for p in want for f in set(want[p]) | set(found.get(p, {}))
           if want[p].get(f) != found.get(p, {}).get(f)]
    print("\n".join(bad) if bad else "every trial file is byte-identical to the reference")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
