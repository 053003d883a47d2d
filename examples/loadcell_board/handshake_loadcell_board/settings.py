"""The rig's settings for this package's kind, checked against their declared ``Param``:
defaults filled in, unknown keys and values out of range refused with what is allowed. The
core checks them the same way before it calls the kind; a script that calls the kind itself
gets the same checks here."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from orchestrator.api import Param


def numbers_for(params: tuple[Param, ...], given: Mapping[str, object], what: str,
                ignore: Iterable[str] = ()) -> dict[str, float]:
    """``given`` completed with each Param's default, every value a number within its range;
    keys in ``ignore`` (a calibration's ``source``) are passed over."""
    known = {p.name: p for p in params}
    skip = set(ignore)
    unknown = sorted(k for k in given if k not in known and k not in skip)
    if unknown:
        raise ValueError(f"{what}: unknown setting(s) {', '.join(unknown)}; allowed: "
                         f"{', '.join(known)}")
    out: dict[str, float] = {}
    for p in params:
        value = given.get(p.name, p.default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{what}: {p.name}={value!r} is not a number")
        for bound, ok, word in ((p.minimum, value >= (p.minimum or 0), "at least"),
                                (p.maximum, value <= (p.maximum or 0), "at most"),
                                (p.above, value > (p.above or 0), "above")):
            if bound is not None and not ok:
                raise ValueError(f"{what}: {p.name}={value!r}; allowed: {word} {bound:g}"
                                 + (f" {p.unit}" if p.unit else ""))
        out[p.name] = float(value)
    return out
