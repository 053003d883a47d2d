"""What a kind provides, declared in one place (:class:`Roles`), and the check the registry
makes of it against the kind's spec before the kind is registered.

``study``, ``analyze``, the dry run and the fast path read these declarations; none of them
asks a kind's name or whether an attribute happens to exist.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass
from typing import Literal, get_args

from orchestrator.api.params import _item, _strip
from orchestrator.spec.questions import Question

# What the simulated participant does while a trial of the kind runs.
Behaviour = Literal["idle", "still", "mirror", "handshakes", "palm", "aim"]
# How the analysis treats the kind's trial files: handshakes are segmented (user study),
# holds are step-like open-loop levels (transient filter, force-map fit).
AnalysisRole = Literal["handshakes", "holds", "delays", "q0", "fsr", None]
Q0Role = Literal["provides", "needs", None]


@dataclass(frozen=True, slots=True)
class Needs:
    """What a kind's trials need of the rig's force sensor, checked at validate time against
    the rig profile's sensor (its kind's ``channels`` and ``reports``): ``force_channels``
    channels, and with ``raw_counts`` the raw ADC counts (a calibration fits a model to them,
    so a sensor that reports newtons cannot serve it)."""

    force_channels: int = 1
    raw_counts: bool = False


@dataclass(frozen=True, slots=True)
class Roles:
    """A kind's roles.

    - ``q0``: ``"provides"`` (it calibrates q0) or ``"needs"`` (it refuses to start without);
    - ``questionnaire``: a questionnaire follows each trial; the spec has ``questions``
      (``tuple[Question, ...]``) and ``scale`` (``int``);
    - ``conditions``: its trials are the conditions a study counterbalances; the spec has
      ``controllers`` (``tuple[str, ...]``) and ``repetitions`` (``int``), and ``plans``
      follows ``PlanContext.controller_order`` when one is given;
    - ``analysis``: how the analysis reads its trial files;
    - ``behaviour``: what the simulated participant does in its trials; ``planned``: they
      make a planned number of handshakes and say when they are done;
    - ``needs``: what its trials need of the rig's force sensor (:class:`Needs`).
    """

    q0: Q0Role = None
    questionnaire: bool = False
    conditions: bool = False
    analysis: AnalysisRole = None
    behaviour: Behaviour = "idle"
    planned: bool = False
    needs: Needs = Needs()


# what each role needs of the spec: field -> (the type's words, the check of a field's type)
_NEEDS: dict[str, dict[str, tuple[str, object]]] = {
    "questionnaire": {"questions": ("tuple[Question, ...]", tuple[Question, ...]),
                      "scale": ("int", int)},
    "conditions": {"controllers": ("tuple[str, ...]", tuple[str, ...]),
                   "repetitions": ("int", int)},
}


def role_problems(kind_name: str, roles: Roles, spec: object) -> list[str]:
    """Where ``roles`` and ``spec`` disagree (empty when they agree), one phrase each."""
    out: list[str] = []
    if roles.behaviour not in get_args(Behaviour):
        out.append(f"behaviour {roles.behaviour!r} is unknown; allowed: "
                   f"{', '.join(get_args(Behaviour))}")
    if roles.analysis not in get_args(AnalysisRole):
        out.append(f"analysis role {roles.analysis!r} is unknown; allowed: "
                   f"{', '.join(str(a) for a in get_args(AnalysisRole))}")
    sensor = roles.needs
    if not (isinstance(sensor, Needs) and isinstance(sensor.force_channels, int)
            and sensor.force_channels >= 1):
        out.append(f"needs {sensor!r} is not Needs(force_channels >= 1, raw_counts: bool)")
    if roles.q0 not in get_args(Q0Role):
        out.append(f"q0 role {roles.q0!r} is unknown; allowed: provides, needs or None")
    for role, needs in _NEEDS.items():
        if not getattr(roles, role):
            continue
        hints = _hints(spec)
        for field, (words, want) in needs.items():
            have = hints.get(field)
            if have is None:
                out.append(f"declares the {role} role but its spec has no '{field}' field; "
                           f"allowed: {field}: {words}")
            elif _strip(have)[0] != want and not _same_items(_strip(have)[0], want):
                out.append(f"declares the {role} role but its spec's '{field}' is "
                           f"{_words(have)}; allowed: {field}: {words}")
    return out


def _hints(spec: object) -> dict[str, object]:
    if not (isinstance(spec, type) and dataclasses.is_dataclass(spec)):
        return {}
    try:
        return dict(typing.get_type_hints(spec, include_extras=True))
    except Exception:  # a plug-in's annotation that does not resolve: no field is known
        return {}


def _same_items(have: object, want: object) -> bool:
    return _item(have) is not None and _item(have) == _item(want)


def _words(hint: object) -> str:
    return getattr(_strip(hint)[0], "__name__", None) or str(_strip(hint)[0])
