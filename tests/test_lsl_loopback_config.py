"""The loopback configuration docs/lab-integration.md gives, as written there (on this test's
own ports), lets ``--lsl-listen`` connect to a marker source within a fraction of the half
second from which no marker may be missed, also when another program opened an outlet after
the source: only the outlet opened last answers the machine-wide query, so the source is
found by the query to KnownPeers, which liblsl sends MulticastMinRTT after the first."""

from __future__ import annotations

import configparser
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

from tests.lsl_ports import own_ports
from tests.lsl_support import lsl_environment, pylsl_or_skip

ROOT = Path(__file__).resolve().parent.parent

CONNECT = """
import sys, time, pylsl
from orchestrator.lab.lsl_listen import MarkerListener
name = sys.argv[1]
source = pylsl.StreamOutlet(pylsl.StreamInfo(name, "Markers", 1, 0, "string", name + "-id"))
later = pylsl.StreamOutlet(pylsl.StreamInfo(name + "-emg", "EMG", 1, 500, "float32", "amp"))
began = time.monotonic()
listener = MarkerListener(pylsl, name, lambda m: None, lambda t: t, lambda *a: None)
listener.start()
listener.connected.wait(5.0)
print(f"{time.monotonic() - began:.3f}", flush=True)
listener.stop()
"""


def _documented_config() -> configparser.ConfigParser:
    text = (ROOT / "docs" / "lab-integration.md").read_text()
    (block,) = re.findall(r"```ini\n(.*?)```", text, re.S)
    config = configparser.ConfigParser()
    config.optionxform = str  # liblsl's keys are CamelCase
    config.read_string("\n".join(line.strip() for line in block.splitlines()))
    return config


def test_the_documented_loopback_config_connects_a_listener_well_within_half_a_second(
        tmp_path: Path) -> None:
    pylsl_or_skip()
    config = _documented_config()
    assert config["lab"]["KnownPeers"] == "{127.0.0.1}"
    base = 40000 + (os.getpid() % 300) * 64  # this test's own ports, apart from lsl_ports'
    config["ports"] = {"BasePort": str(base), "PortRange": "64"}
    config["multicast"]["MulticastPort"] = str(base - 1)
    env = lsl_environment(tmp_path)
    with open(env["LSLAPICFG"], "w") as f:
        config.write(f)
    seconds = []
    for k in range(2):
        done = subprocess.run([sys.executable, "-c", CONNECT, f"src{os.getpid()}x{k}"],
                              env=env, capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        seconds.append(float(done.stdout))
    assert max(seconds) < 0.3, seconds  # 0.52 s with liblsl's default MulticastMinRTT


HEARS = """
import json, sys, time, pylsl
from orchestrator.lab.lsl_listen import MarkerListener
got = []
began = pylsl.local_clock()
listener = MarkerListener(pylsl, sys.argv[1], got.append, lambda t: t, lambda *a: None)
listener.start()
time.sleep(2.0)
listener.stop()
print(json.dumps({"began": began, "got": [[m["marker"], m["lsl_time"], m["source_id"]]
                                          for m in got]}))
"""


def test_the_docs_marker_source_is_heard_from_half_a_second_on(tmp_path: Path) -> None:
    pylsl_or_skip()
    text = (ROOT / "docs" / "lab-integration.md").read_text()
    section = text[text.index("## External markers"):text.index("## The XDF workflow")]
    (snippet,) = re.findall(r"```python\n(.*?)```", section, re.S)
    name = f"EMG-triggers{os.getpid()}"
    assert '"EMG-triggers"' in snippet
    env = own_ports(lsl_environment(tmp_path))
    source = subprocess.Popen([sys.executable, "-c",
                               snippet.replace('"EMG-triggers"', repr(name))], env=env)
    try:
        time.sleep(1.0)  # the source first, as the docs say
        done = subprocess.run([sys.executable, "-c", HEARS, name], env=env,
                              capture_output=True, text=True, timeout=60)
    finally:
        source.kill()
        source.wait()
    assert done.returncode == 0, done.stderr
    heard = json.loads(done.stdout)
    ks = [int(marker.split("-")[1]) for marker, _ts, _sid in heard["got"]]
    assert ks == list(range(ks[0], ks[0] + len(ks))) and len(ks) >= 10  # none missed
    assert heard["got"][0][1] - heard["began"] < 0.5  # so none from half a second on
    assert {sid for _m, _ts, sid in heard["got"]} == {"amp-1234"}
