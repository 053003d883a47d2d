"""A hostile controller type for the tests: it returns what no controller should, raises, or
stalls the tick, chosen by its ``behaviour`` parameter. It is installed as a plug-in (a
``handshake.controllers`` entry point) so it reaches the hand only the way any plug-in can."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from orchestrator.control.controllers import ControllerInputs, ControllerType

VALUES = {"nan": math.nan, "inf": math.inf, "negative": -25.0, "huge": 1e9}


@dataclass
class Hostile:
    name: str
    behaviour: str
    returns: ClassVar[str] = "force"
    uses_q0: ClassVar[bool] = True
    slept: bool = False

    def step(self, inp: ControllerInputs) -> float:
        if self.behaviour == "raises":
            raise RuntimeError("the plug-in's own bug")
        if self.behaviour in ("spins", "blocks") and os.environ.get("HOSTILE_MARK"):
            Path(os.environ["HOSTILE_MARK"]).write_text("stuck")  # a test's cue to signal
        if self.behaviour == "spins":  # pure Python that never returns
            while True:
                pass
        if self.behaviour == "blocks":  # a C call that holds the thread (not the GIL)
            time.sleep(3600)
        if self.behaviour == "slow":  # every tick past the bound, returning each time
            time.sleep(0.4)
            return 10.0
        if self.behaviour == "sleeps":
            if not self.slept:
                self.slept = True
                time.sleep(1.0)
            return 10.0
        return VALUES[self.behaviour]


@dataclass
class HostileClosure(Hostile):
    """The same, as a controller that returns a closure in ticks instead of a force."""

    returns: ClassVar[str] = "closure"


def _build(name: str, params: Mapping[str, Any]) -> Hostile:
    if params["behaviour"] == "unbuildable":
        raise OSError("gains.csv: no such file")
    kind = HostileClosure if params.get("returns") == "closure" else Hostile
    return kind(name, str(params["behaviour"]))


HOSTILE = ControllerType(
    "hostile", "returns NaN, inf, negative or huge forces, raises, sleeps 1 s in a tick, spins "
    "or blocks forever, takes 0.4 s every tick, or cannot be built",
    {"behaviour": {"enum": [*VALUES, "raises", "sleeps", "spins", "blocks", "slow",
                                    "unbuildable"]},
     "returns": {"enum": ["force", "closure"]}}, _build, ("behaviour",))
