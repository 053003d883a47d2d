"""An LSL inlet in its own process, for the tests: ``python tests/lsl_inlet.py PREFIX OUT``.

Resolves PREFIX-sensors, PREFIX-hand and PREFIX-markers by name, prints ``ready`` once all
three inlets are open, pulls until the marker ``run_ended`` has come and the streams have
been quiet for a second, then writes every sample and time stamp to OUT as JSON. With
``--stall`` it opens the inlets and never pulls (a stalled consumer).
"""

from __future__ import annotations

import json
import sys
import time

import pylsl


def main() -> int:
    prefix, out = sys.argv[1], sys.argv[2]
    stall = "--stall" in sys.argv
    inlets = {}
    deadline = time.monotonic() + 60
    for kind in ("sensors", "hand", "markers"):
        found = pylsl.resolve_byprop("name", f"{prefix}-{kind}", 1, max(0.1, deadline -
                                                                      time.monotonic()))
        if not found:
            print(f"not found: {prefix}-{kind}", flush=True)
            return 1
        inlet = pylsl.StreamInlet(found[0], max_buflen=360, processing_flags=0)
        inlet.open_stream(timeout=10)
        inlets[kind] = inlet
    info = {k: {"source_id": i.info().source_id(), "desc": i.info().as_xml()}
            for k, i in inlets.items()}
    print("ready", flush=True)
    if stall:
        time.sleep(600)
        return 0
    data = {k: {"samples": [], "stamps": []} for k in inlets}
    ended_at = None
    quiet_since = time.monotonic()
    while time.monotonic() < deadline:
        got = False
        for kind, inlet in inlets.items():
            samples, stamps = inlet.pull_chunk(timeout=0.05)
            if stamps:
                got = True
                data[kind]["samples"].extend(samples)
                data[kind]["stamps"].extend(stamps)
                if kind == "markers" and any('"run_ended"' in s[0] for s in samples):
                    ended_at = time.monotonic()
        if got:
            quiet_since = time.monotonic()
        if ended_at is not None and time.monotonic() - quiet_since > 1.0:
            break
    with open(out, "w") as f:
        json.dump({"info": info, "data": data}, f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
