"""The orchestrator's name for the one clock; the implementations live in ``hardware.clock``."""

from hardware.clock import MonotonicClock, VirtualClock

__all__ = ["MonotonicClock", "VirtualClock"]
