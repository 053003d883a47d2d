"""Real LSL on the loopback interface for the tests: a config that keeps discovery on this
machine, a skip (saying why) when pylsl cannot load liblsl, and a short protocol."""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import pytest

LSL_CONFIG = """\
[ports]
IPv6 = disable
[multicast]
ResolveScope = machine
[lab]
KnownPeers = {127.0.0.1}
[tuning]
MulticastMinRTT = 0.05
[log]
level = -2
"""


def lsl_environment(tmp: Path) -> dict[str, str]:
    """The environment for processes that use LSL: the loopback-only config (LSLAPICFG)."""
    cfg = tmp / "lsl_api.cfg"
    cfg.write_text(LSL_CONFIG)
    env = dict(os.environ)
    env["LSLAPICFG"] = str(cfg)
    env["PYTHONPATH"] = str(Path(__file__).resolve().parent.parent)
    return env


def pylsl_or_skip():
    """pylsl with liblsl loaded, or skip the test saying why."""
    try:
        import pylsl

        pylsl.library_version()
    except (ImportError, RuntimeError, OSError) as exc:
        pytest.skip(f"pylsl cannot load liblsl ({type(exc).__name__}: {exc}); "
                    "pip install 'handshake-orchestrator[lsl]'")
    return pylsl


def short_protocol(tmp: Path, *, prefix: str | None = None, extra: str = "") -> tuple[Path, str]:
    """A two-trial step protocol with its own stream prefix (tests run side by side)."""
    prefix = prefix or f"t{uuid.uuid4().hex[:10]}"
    text = f"""\
name: lslstep
hardware:
  hand:    {{url: "qbsim://rig"}}
  sensors: {{url: "fsrsim://rig", rate_hz: 100}}
rate_hz: 100
phases:
  - kind: step
    levels: [8000, 15000]
    hold_s: 1.0
    repeats: 2
    rest_s: 0.5
lsl:
  prefix: {prefix}
{extra}"""
    path = tmp / "lslstep.yaml"
    path.write_text(text)
    return path, prefix
