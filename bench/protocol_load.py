"""How long validating a protocol takes, against plain ``yaml.safe_load`` of the same text.

    python bench/protocol_load.py [--n 40]

Prints validations per second for every shipped protocol and the bad-protocol corpus, and the
ratio to parsing the same text with ``yaml.safe_load`` alone (the floor any YAML loader pays),
measured side by side in this run.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import yaml

from orchestrator.protocol import validate_text

ROOT = Path(__file__).resolve().parent.parent


def per_second(fn, texts: list[str], n: int) -> float:
    start = time.perf_counter()
    for _ in range(n):
        for t in texts:
            fn(t)
    return n * len(texts) / (time.perf_counter() - start)


def safe_load_or_none(text: str) -> object:
    try:
        return yaml.safe_load(text)
    except (yaml.YAMLError, ValueError):
        return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=40, help="rounds over each set (default 40)")
    n = ap.parse_args().n
    sets = {
        "shipped protocols": [p.read_text() for p in sorted((ROOT / "protocols").glob("*.yaml"))],
        "bad-protocol corpus": [p.read_bytes().decode("utf-8", "replace") for p in
                                sorted((ROOT / "tests/data/bad_protocols").glob("*.yaml"))],
    }
    for name, texts in sets.items():
        rounds = max(1, n // 10) if len(texts) > 20 else n
        base = per_second(safe_load_or_none, texts, rounds)
        ours = per_second(lambda t: validate_text(t, "bench.yaml"), texts, rounds)
        print(f"{name:20s} ({len(texts):3d} files): validate {ours:8.0f}/s, "
              f"yaml.safe_load {base:8.0f}/s, ratio {ours / base:.2f} "
              f"({1000 / ours:.2f} ms per file)")


if __name__ == "__main__":
    main()
