"""An LSL configuration for one test alone: discovery on this machine only, on ports no other
LSL program uses.

On a machine shared with other LSL programs the default port range (16572 and the 31 after
it) fills up; an outlet then takes a random port that a unicast query never asks, and only
the last outlet opened answers on the shared multicast port. liblsl reads ``KnownPeers``
from ``[lab]``.
"""

from __future__ import annotations

import os
from pathlib import Path

CONFIG = ("[ports]\nIPv6 = disable\nBasePort = {base}\nPortRange = 64\n"
          "[multicast]\nResolveScope = machine\nMulticastPort = {mcast}\n"
          "[lab]\nKnownPeers = {{127.0.0.1}}\n[tuning]\nMulticastMinRTT = 0.05\n"
          "[log]\nlevel = {level}\n")


def own_ports(env: dict[str, str], log_level: int = -2) -> dict[str, str]:
    """``env`` (from ``lsl_environment``) with its LSLAPICFG file rewritten to ports of this
    process's own (64 from 20000 + 64 * (pid mod 300)); liblsl's messages from ``log_level``
    up (-2 errors only, 0 information too)."""
    base = 20000 + (os.getpid() % 300) * 64
    Path(env["LSLAPICFG"]).write_text(CONFIG.format(base=base, mcast=base - 1,
                                                    level=log_level))
    return env
