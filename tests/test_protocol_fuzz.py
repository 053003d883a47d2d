"""Fuzzing the protocol loader: whatever the text, it raises nothing but ProtocolError, every
problem has a real position and the house format, and a Protocol comes out only when the text
is valid -- then it satisfies every rule, re-checked here independently of the validator."""

from __future__ import annotations

import re
import string
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from orchestrator.protocol import (
    Problem,
    Protocol,
    ProtocolError,
    parse_text,
    validate_text,
)
from tests.conftest import FUZZ

PROTOCOLS = Path(__file__).parent.parent / "protocols"
from tests.test_protocol_shipped import SHIPPED  # noqa: E402

SEEDS_TEXT = [p.read_text() for p in SHIPPED]
SEEDS_DATA = [yaml.safe_load(t) for t in SEEDS_TEXT]

YAML_LINE_BREAKS = re.compile("\r\n|[\n\r\x85\u2028\u2029]")

# --- strategies ------------------------------------------------------------------------------

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.sampled_from([0, 1, -1, 19000, 19001, 44, 10**30, 3, 8000, 15000]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["C1", "C9", "P", "step", "blocks", "shuffled", "manual", "x", ""]),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.sampled_from(["kind", "seed", "w", "url", "zz", "1"]) | st.text(
            max_size=6), inner, max_size=4),
    ),
    max_leaves=8,
)


def paths(x: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path into a nested structure (the root included)."""
    out = [prefix]
    if isinstance(x, dict):
        for k, v in x.items():
            out += paths(v, (*prefix, k))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            out += paths(v, (*prefix, i))
    return out


def get(x: Any, path: tuple) -> Any:
    for p in path:
        x = x[p]
    return x


@st.composite
def mutated_data_texts(draw) -> str:
    """A shipped protocol with one to three structural edits: delete, replace, add a key."""
    data = yaml.safe_load(yaml.safe_dump(draw(st.sampled_from(SEEDS_DATA))))  # deep copy
    for _ in range(draw(st.integers(1, 3))):
        all_paths = paths(data)
        path = draw(st.sampled_from(all_paths[1:] or all_paths))
        parent_path, last = path[:-1], path[-1] if path else None
        parent = get(data, parent_path) if path else None
        action = draw(st.sampled_from(["delete", "replace", "add", "swap"]))
        if parent is None:
            data = draw(values)
            break
        if action == "delete":
            del parent[last]
        elif action == "replace":
            parent[last] = draw(values)
        elif action == "swap":  # a type swap that keeps the "shape" plausible
            old = parent[last]
            parent[last] = (str(old) if not isinstance(old, str) else
                            draw(st.sampled_from([0, 1.5, True, None, [old], {"x": old}])))
        else:
            target = get(data, parent_path)
            if isinstance(target, dict):
                target[draw(st.text(string.ascii_lowercase + "_", min_size=1, max_size=8))] = (
                    draw(values))
            elif isinstance(target, list):
                target.insert(draw(st.integers(0, len(target))), draw(values))
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True)


@st.composite
def mutated_texts(draw) -> str:
    """A shipped protocol's text with random character-level edits."""
    text = draw(st.sampled_from(SEEDS_TEXT))
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(text)))
        j = min(len(text), i + draw(st.integers(0, 20)))
        ins = draw(st.one_of(
            st.text(max_size=6),
            st.sampled_from(["\t", ":", "- ", "  ", "\n", "[", "}", "&a", "*a", "!!", "'", '"',
                             "<<: *a", "? ", "---\n", "{", "#", "%YAML 1.1\n", "\x00", "\ufeff"]),
        ))
        text = text[:i] + ins + text[j:]
    return text


random_texts = st.text(max_size=200) | st.binary(max_size=200).map(
    lambda b: b.decode("latin-1"))
any_text = st.one_of(mutated_data_texts(), mutated_texts(), random_texts)

# --- the properties -----------------------------------------------------------------------------


def _channels(p: Protocol) -> int:
    """How many channels the board streams: the protocol's own ``hardware:`` when it says,
    else the rig's (the shipped simulated rig, on which a protocol without it runs)."""
    given = (yaml.safe_load(p.text) or {}).get("hardware") or {}
    if isinstance(given, dict) and "channels" in (given.get("sensors") or {}):
        return int(p.hardware.sensors.channels)
    from orchestrator.rigfile import load_rig
    from orchestrator.shipped import rig_path

    return int(load_rig(rig_path("sim")).sensors.settings["channels"])


def protocol_is_sane(p: Protocol) -> None:
    """The rules of the format, re-stated without the validator's code."""
    q_max = p.safety.q_max
    assert isinstance(q_max, int) and 0 <= q_max <= 19000
    assert p.safety.f_max_n > 0 and p.safety.f_h_trip_n > 0 and p.rate_hz > 0
    assert p.delay_s >= 0 and p.calibration.contact_threshold_n > 0
    assert all(0 <= q0 <= q_max for q0 in p.calibration.q0_by_hand_size.values())
    names = [ph.name for ph in p.phases]
    assert p.phases and len(names) == len(set(names))
    for c in p.controllers.values():
        shapes = {"preset": {"preset"}, "family": {"w", "F_int"}, "proportional": {"k"}}
        assert set(c.params) == shapes[c.type]
    for ph in p.phases:
        if ph.kind == "step":
            assert ph.levels and all(0 <= q <= q_max for q in ph.levels)
            assert ph.hold_s > 0 and ph.repeats >= 1
        elif ph.kind == "pseudorandom":
            assert isinstance(ph.seed, int) and 0 <= ph.q_min < ph.q_max <= q_max
            assert 1 <= ph.count <= ph.q_max - ph.q_min + 1 and ph.hold_s > 0
        elif ph.kind == "user_study":
            assert set(ph.controllers) <= set(p.controllers)
            assert len(set(ph.controllers)) == len(ph.controllers)
            assert ph.order != "shuffled" or ph.seed is not None
            assert ph.scale >= 2 and ph.questions and ph.max_trial_s > 0
        elif ph.kind == "delay_preference":
            assert ph.controller in p.controllers
            assert 0 <= ph.min_s <= ph.start_s <= ph.max_s and ph.min_s < ph.max_s
        elif ph.kind == "calibrate_q0":
            assert 0 <= ph.start_q < ph.q_limit <= q_max
        elif ph.kind == "fsr_calibration":
            cell = ph.load_cell
            assert (cell.channel is None) != (cell.file is None)
            assert cell.channel is None or 3 <= cell.channel < _channels(p)


def check(text: str) -> None:
    problems = validate_text(text, "fuzz.yaml")
    lines = len(YAML_LINE_BREAKS.split(text)) + 1  # YAML counts NEL, LS and PS as breaks too
    for pr in problems:
        assert isinstance(pr, Problem)
        assert 1 <= pr.line <= lines and pr.col >= 1, pr
        assert str(pr).startswith(f"fuzz.yaml:{pr.line}:{pr.col}: ") and "; " in pr.message, pr
    try:
        protocol = parse_text(text, "fuzz.yaml")
    except ProtocolError as exc:
        assert problems and exc.problems == problems
        return
    assert problems == []
    protocol_is_sane(protocol)


@pytest.mark.slow
@FUZZ
@given(any_text)
def test_loader_raises_only_protocol_error_and_accepts_only_sane_protocols(text):
    check(text)


def test_the_fuzz_seeds_themselves_are_valid():
    """The mutations start from valid texts, so a rejection is caused by the mutation."""
    for text in SEEDS_TEXT:
        check(text)
        assert validate_text(text, "seed.yaml") == []
