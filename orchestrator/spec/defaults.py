"""The thesis's values for the parts every protocol has (the schema advertises them, the
builder applies them), and the merge of defaults with what a file gives."""

from __future__ import annotations

import copy
from typing import Any

from hardware.base import DEVICE_Q_MAX, MOTOR_TOP_SPEED_TICKS_PER_S
from orchestrator.control.controllers import PRESETS

CORE_DEFAULTS: dict[str, Any] = {
    "description": "",
    "hand": {"url": "qbsim://rig", "id": 1, "baudrate": 2_000_000, "timeout_s": 0.05, "retries": 2},
    "sensors": {"url": "fsrsim://rig", "baudrate": 115200, "rate_hz": 100, "channels": 3},
    "rate_hz": 100,
    "delay_s": 0.12,
    "calibration": {
        "contact_threshold_n": 0.1,
        "force_map": [0.02, -2.86, 157.2],
        "q0_by_hand_size": {1: 8500, 2: 9000, 3: 10000, 4: 11000, 5: 12000},
    },
    "fsr": {"rm_ohm": 3300.0, "noise_counts": 3, "cubic": [2.86e-9, -1.85e-5, 0.049]},
    "safety": {
        "q_max": DEVICE_Q_MAX,
        "f_max_n": 40.0,
        "rate_limit_ticks_per_s": MOTOR_TOP_SPEED_TICKS_PER_S,
        "f_h_trip_n": 80.0,
        "current_trip_ma": 740.0,
        "sensor_watchdog_s": 0.25,
        "guardian_timeout_s": 0.150,
    },
    "controllers": {name: {"preset": name} for name in PRESETS},
}


def merged(defaults: dict[str, Any], given: dict[str, Any] | None) -> dict[str, Any]:
    out = copy.deepcopy(defaults)
    out.update(given or {})
    return out
