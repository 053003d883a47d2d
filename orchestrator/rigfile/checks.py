"""Checks of a rig profile a schema cannot express: every fit names where it came from, the
curves increase where they are used, and each device's driver is one the rig can load."""

from __future__ import annotations

from typing import Any

from orchestrator.protocol.checks import _cubic_of, _first_turn
from orchestrator.spec.defaults import CORE_DEFAULTS
from orchestrator.spec.problems import Problem
from orchestrator.spec.yamldoc import Doc, Path_

_SOURCE_ALLOWED = ("allowed: {file: FIT_FILE, date: YYYY-MM-DD, sha256: HEX} or {session: "
                   "FOLDER, date: YYYY-MM-DD, sha256: HEX}, or {reference: TEXT} for a "
                   "published value")


def source_problems(doc: Doc, source: Any, path: Path_) -> list[Problem]:
    """A fit's ``source:`` names a file or a session with its date and hash, or a reference."""
    if not isinstance(source, dict):
        return []  # the schema reports it
    origins = [k for k in ("file", "session", "reference") if k in source]
    if len(origins) != 1:
        what = "names none of file, session, reference" if not origins else (
            f"names {' and '.join(origins)}")
        return [doc.problem(path, f"{'.'.join(map(str, path))} {what}; {_SOURCE_ALLOWED}")]
    if origins[0] != "reference":
        missing = [k for k in ("date", "sha256") if k not in source]
        if missing:
            return [doc.problem(path, f"{'.'.join(map(str, path))} names a {origins[0]} but "
                                f"not its {' and '.join(missing)}; {_SOURCE_ALLOWED}")]
    return []


def _known(kind: str) -> dict[str, Any] | None:
    """The registered drivers of ``kind`` (``hands`` or ``sensors``); None before the device
    registry exists (then any name passes here and the run refuses an unknown one)."""
    try:
        from orchestrator.devices import device_registry  # type: ignore[import-not-found]
    except ImportError:
        return None
    return dict(getattr(device_registry(), kind))


def rig_problems(doc: Doc, data: dict[str, Any]) -> list[Problem]:
    out: list[Problem] = []
    devices = data["devices"]
    for device, kind in (("hand", "hands"), ("sensors", "sensors")):
        known = _known(kind)
        name = devices[device]["driver"]
        if known is not None and name not in known:
            out.append(doc.problem(("devices", device, "driver"), f"devices.{device}.driver "
                                   f"'{name}' is not an installed {device} driver; allowed: "
                                   f"{', '.join(sorted(known)) or 'none installed'} "
                                   "(`handshake plugins` lists them)"))
    cal = data.get("calibration") or {}
    for fit in ("sensor_model", "force_map", "q0_by_hand_size"):
        if isinstance(cal.get(fit), dict):
            out.extend(source_problems(doc, cal[fit].get("source"),
                                       ("calibration", fit, "source")))
    for i, old in enumerate(data.get("history") or ()):
        if isinstance(old.get("fit"), dict) and "source" in old["fit"]:
            out.extend(source_problems(doc, old["fit"]["source"], ("history", i, "fit",
                                                                   "source")))
    safety = {**CORE_DEFAULTS["safety"], **(data.get("safety") or {})}
    fmap = _cubic_of((cal.get("force_map") or {}).get("coefficients"))
    if fmap is not None and not fmap.is_increasing_on(0.0, float(safety["f_max_n"])):
        out.append(doc.problem(("calibration", "force_map", "coefficients"),
                               "calibration.force_map is not increasing on 0.."
                               f"{safety['f_max_n']} N (safety.f_max_n); allowed: a3, a2, a1 "
                               "with a positive slope on that range (thesis: 0.02, -2.86, "
                               "157.2)"))
    model = cal.get("sensor_model") or {}
    cubic = _cubic_of(model.get("cubic"))
    if cubic is not None:
        trip = float(safety["f_h_trip_n"])
        turn = _first_turn(cubic)
        if cubic.a1 <= 0 or (turn is not None and cubic(turn) < trip):
            out.append(doc.problem(("calibration", "sensor_model", "cubic"),
                                   "calibration.sensor_model.cubic is not increasing up to "
                                   f"safety.f_h_trip_n = {trip:g} N; allowed: a3, a2, a1 with "
                                   "a1 > 0, increasing up to the trip force (thesis: 2.86e-9, "
                                   "-1.85e-5, 0.049)"))
    return out
