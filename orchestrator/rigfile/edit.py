"""Writing a new fit into a rig profile as a line-level edit, so the file's comments and
layout stay: the fit's lines are replaced (or added under ``calibration:``), and the fit it
replaces is appended to ``history:`` with its source and the date it was replaced. The new
text is checked as a rig profile before it is written, atomically."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml

from orchestrator.rigfile.profile import RigProfile, parse_rig


def _flow(x: Any) -> str:
    """A value as one line of YAML (JSON is YAML's flow style)."""
    return json.dumps(x, separators=(", ", ": "))


def _node(root: yaml.Node, key: str) -> tuple[yaml.Node, yaml.Node] | None:
    if isinstance(root, yaml.MappingNode):
        for k, v in root.value:
            if isinstance(k, yaml.ScalarNode) and k.value == key:
                return k, v
    return None


def _end_line(text: str, node: yaml.Node) -> int:
    """The 0-based line after a node's last line: a block's end mark stands at the next
    token, so the lines before it that are blank or only a comment (the next key's) stay."""
    end = node.end_mark
    lines = text.splitlines()
    stop = end.line + (1 if end.line < len(lines) and lines[end.line][:end.column].strip()
                       else 0)
    while stop - 1 > node.start_mark.line and (
            not lines[stop - 1].strip() or lines[stop - 1].lstrip().startswith("#")):
        stop -= 1
    return stop


def _block(indent: int, key: str, fit: dict[str, Any]) -> list[str]:
    pad = " " * indent
    return [f"{pad}{key}:"] + [f"{pad}  {k}: {_flow(v)}" for k, v in fit.items()]


def with_fit(rig: RigProfile, key: str, fit: dict[str, Any], replaced: str) -> str:
    """The rig profile's text with ``calibration.<key>`` set to ``fit`` and the old fit, if
    any, appended to ``history:``."""
    lines = rig.text.splitlines()
    root = rig.doc.root
    cal = _node(root, "calibration")
    old = (rig.data.get("calibration") or {}).get(key)
    if cal is None:
        lines += ["", "calibration:", *_block(2, key, fit)]
    else:
        cal_key, cal_value = cal
        found = _node(cal_value, key)
        if found is not None:
            k, v = found
            start, stop = k.start_mark.line, _end_line(rig.text, v)
            block = _block(k.start_mark.column, key, fit)
            note = lines[start].partition(f"{key}:")[2].strip()  # the key line's comment
            if note.startswith("#") and isinstance(v, yaml.MappingNode) and not v.flow_style:
                block[0] = f"{block[0]:<{len(lines[start]) - len(note)}}{note}"
            lines[start:stop] = block
        elif isinstance(cal_value, yaml.MappingNode) and cal_value.value and (
                cal_value.flow_style is not True):
            first = cal_value.value[0][0].start_mark
            at = _end_line(rig.text, cal_value)
            lines[at:at] = _block(first.column, key, fit)
        else:  # an empty or one-line calibration: rewritten as a block
            start = cal_key.start_mark.line
            merged = {**(rig.data.get("calibration") or {}), key: fit}
            stop = _end_line(rig.text, cal_value)
            lines[start:stop] = ["calibration:"] + [
                ln for k2, v2 in merged.items()
                for ln in (_block(2, k2, v2) if isinstance(v2, dict) else
                           [f"  {k2}: {_flow(v2)}"])]
    if old is not None:
        lines = _with_history(lines, rig, {"calibration": key, "replaced": replaced,
                                           "fit": old})
    return "\n".join(lines) + "\n"


def _with_history(lines: list[str], rig: RigProfile, entry: dict[str, Any]) -> list[str]:
    """``lines`` with ``entry`` appended to the history list (made when there is none)."""
    text = "\n".join(lines) + "\n"
    root = yaml.compose(text)  # the fit's lines moved: positions from the edited text
    found = _node(root, "history") if root is not None else None
    item = f"  - {_flow(entry)}"
    if found is None:
        return [*lines, "", "history:", item]
    k, v = found
    if isinstance(v, yaml.SequenceNode) and v.value and v.flow_style is not True:
        at = _end_line(text, v)
        return lines[:at] + [item] + lines[at:]
    old = rig.history  # empty or on one line: rewritten as a block list
    start, stop = k.start_mark.line, _end_line(text, v)
    return lines[:start] + ["history:"] + [f"  - {_flow(h)}" for h in old] + [item] + \
        lines[stop:]


def write_fit(rig: RigProfile, key: str, fit: dict[str, Any], replaced: str) -> RigProfile:
    """Write the new fit into the rig's file atomically; the written profile, checked."""
    from orchestrator.recording.storage import atomic_write_text

    text = with_fit(rig, key, fit, replaced)
    checked = parse_rig(text, rig.shown, rig.path, rig.shown)  # RigError: nothing written
    atomic_write_text(Path(rig.path), text, prefix=".rig-", session_file=False)
    return checked
