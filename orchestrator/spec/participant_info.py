"""Participant information: the protocol's non-identifying fields (age band, handedness, hand
length ...), asked before the session and stored in its manifest.

A field is a choice among fixed answers, a number in a range, or short text. Nothing here may
identify a person: text that looks like a name, an e-mail address or a phone number is
refused, and the participant id itself stays a pseudonym (``session.PARTICIPANT_RE``).
Pure: no I/O; the commands ask and pass the answers in.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from orchestrator.core.seeds import made_up_answer_seed

SCHEMA: dict[str, Any] = {
    "type": "array",
    "description": "non-identifying facts asked before the session, stored in its manifest",
    "items": {
        "type": "object",
        "additionalProperties": False,
        "required": ["id", "label"],
        "properties": {
            "id": {"type": "string", "pattern": "^[a-z][a-z0-9_]{0,31}$"},
            "label": {"type": "string", "minLength": 1},
            "choices": {"type": "array", "minItems": 2, "items": {"type": "string",
                                                                   "minLength": 1}},
            "min": {"type": "number"},
            "max": {"type": "number"},
            "text": {"type": "boolean", "description": "short free text (never a name)"},
        },
    },
}
_WORD = r"[^\W\d_]+(?:['’-][^\W\d_]+)*"  # letters only, with ' ’ - inside (O'Neill)
_LETTERS_ONLY = re.compile(rf"{_WORD}(?: {_WORD})*")
_PARTICLES = frozenset("de la le da di del della van von der den du dos das bin ibn al el y"
                       .split())
# words no name is made of: a remark that has one of them is a description, not a name
_ORDINARY = frozenset("""
    a an the and or but not no none nothing yes ok with without of in on at to for from by
    after before during while since is was are were has had have wears wore uses used very
    some slight slightly left right both hand hands arm finger fingers ring glasses watch
    tired nervous cold warm injured injury pain sore remarks comment unknown other same
    """.split())
_CONTACT = re.compile(r"@|\d[\d ()+-]{5,}\d")
MAX_TEXT = 40


class InfoError(ValueError):
    """A value the protocol's participant_info refuses; the message says what and why."""


@dataclass(frozen=True, slots=True)
class InfoField:
    """One field: exactly one of ``choices``, a numeric range, or ``text``."""

    id: str
    label: str
    choices: tuple[str, ...] = ()
    min: float | None = None
    max: float | None = None
    text: bool = False
    # a dry run answers with this attribute of the simulated participant (e.g. hand_size)
    simulated_by: str | None = None

    def check(self, value: str) -> str | float:
        """The stored value for ``value`` as typed; InfoError saying why it is refused."""
        value = value.strip()
        if self.choices:
            if value not in self.choices:
                raise InfoError(f"{self.id}: {value[:40]!r} is not one of "
                                f"{', '.join(self.choices)}")
            return value
        if self.text:
            if len(value) > MAX_TEXT:
                raise InfoError(f"{self.id}: at most {MAX_TEXT} characters")
            if looks_like_name(value) or _CONTACT.search(value):
                raise InfoError(f"{self.id}: {value[:40]!r} looks like a name or contact "
                                "detail; participant information must not identify anyone "
                                "(sessions are pseudonymous): describe, do not name")
            return value
        try:
            number = float(value)
        except ValueError:
            raise InfoError(f"{self.id}: {value[:40]!r} is not a number") from None
        lo = -math.inf if self.min is None else self.min
        hi = math.inf if self.max is None else self.max
        if not (math.isfinite(number) and lo <= number <= hi):
            raise InfoError(f"{self.id}: {number:g} is outside {self.min:g}..{self.max:g}"
                            if self.min is not None and self.max is not None else
                            f"{self.id}: {number:g} is out of range")
        return number

    def simulated(self, participant: str) -> str | float:
        """A stable made-up answer for a dry run's participant."""
        h = made_up_answer_seed(participant, self.id)
        if self.choices:
            return self.choices[h % len(self.choices)]
        if self.text:
            return "(dry run)"
        lo = self.min if self.min is not None else 0.0
        hi = self.max if self.max is not None else lo + 10.0
        return round(lo + (hi - lo) * (h % 1000) / 999, 1)


def looks_like_name(value: str) -> bool:
    """Letters-only text shaped like a name: capitalised words ("Maria", "Anna Rossi", "Jean
    Luc de la Cruz"), or two or three words of any case ("john smith") none of which is an
    ordinary word of a remark ("wears glasses" is not a name). Lower-case single words and
    text with digits or other signs are not names."""
    if not _LETTERS_ONLY.fullmatch(value):
        return False
    core = [w for w in value.split() if w.lower() not in _PARTICLES]
    if not core or any(w.lower() in _ORDINARY for w in core):
        return False
    if all(w[0].isupper() and not w.isupper() for w in core):
        return True
    return 2 <= len(core) <= 3


def fields_from(data: Sequence[Mapping[str, Any]] | None) -> tuple[InfoField, ...]:
    """The protocol's fields (validated data)."""
    return tuple(InfoField(str(f["id"]), str(f["label"]), tuple(f.get("choices") or ()),
                           f.get("min"), f.get("max"), bool(f.get("text", False)))
                 for f in data or ())


def field_problems(data: Any) -> list[tuple[tuple[str | int, ...], str]]:
    """(path, message) for fields that are not exactly one kind, or reuse an id."""
    out: list[tuple[tuple[str | int, ...], str]] = []
    seen: set[str] = set()
    for i, f in enumerate(data if isinstance(data, list) else []):
        if not isinstance(f, dict):
            continue
        kinds = [bool(f.get("choices")), "min" in f or "max" in f, bool(f.get("text"))]
        if sum(kinds) != 1:
            out.append((("participant_info", i), f"participant_info[{i}] must be one of: "
                        "choices: [...], a range (min:, max:), or text: true"))
        if f.get("id") in seen:
            out.append((("participant_info", i, "id"), f"participant_info id '{f['id']}' is "
                        "used twice; allowed: unique ids"))
        seen.add(str(f.get("id")))
    return out


def parse_assignments(items: Sequence[str]) -> dict[str, str]:
    """``--info id=value`` options -> {id: value}; InfoError for a malformed one."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InfoError(f"--info {item!r}: expected ID=VALUE, e.g. --info handedness=right")
        out[key.strip()] = value
    return out


def collect(fields: Sequence[InfoField], given: Mapping[str, str], participant: str,
            simulate: bool) -> dict[str, str | float]:
    """Every field's checked value: from ``given``, else simulated (dry run); InfoError for an
    unknown id, a refused value, or (not simulating) a missing one."""
    known = {f.id: f for f in fields}
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise InfoError(f"--info {unknown[0]}: the protocol asks for "
                        f"{', '.join(known) or 'no participant information'}")
    out: dict[str, str | float] = {}
    missing = []
    for f in fields:
        if f.id in given:
            out[f.id] = f.check(given[f.id])
        elif simulate:
            out[f.id] = f.simulated(participant)
        else:
            missing.append(f.id)
    if missing:
        raise InfoError(f"participant information missing: {', '.join(missing)}; give it "
                        f"with --info {missing[0]}=VALUE (one --info per field)")
    return out
