"""One field declaration gives a kind its defaults, its JSON Schema fragment, the range and
closure checks at file:line:col, and the typed build; checks of several fields get the built
spec. The kind is docs/plugins.md's one-screen example, installed as a plug-in."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from tests.plugin_dists import ROOT, handshake, make_dist

SOURCE = ROOT / "tests" / "data" / "plugins" / "grip_hold.py"
PROTOCOL = """\
name: grip
safety: {{q_max: 12000}}
phases:
  - kind: grip_hold
{body}"""


def _kind():  # the module, imported in-process
    spec = importlib.util.spec_from_file_location("grip_hold", SOURCE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["grip_hold"] = module  # dataclasses resolve annotations through it
    spec.loader.exec_module(module)
    return module.KIND


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_dist(tmp_path_factory.mktemp("site"), "grip-lab",
                     {"handshake.phases": {"grip_hold": "grip_hold:KIND"}},
                     {"grip_hold.py": SOURCE.read_text()})


def test_the_declaration_gives_the_defaults_and_the_typed_build() -> None:
    kind = _kind()
    assert dict(kind.defaults) == {"level": 9000, "hold_s": 2.0, "repeats": 3, "rest_s": 1.0}
    spec = kind.build(kind.values({"kind": "grip_hold", "hold_s": 3}))
    assert (spec.name, spec.kind, spec.level, spec.repeats) == ("grip_hold", "grip_hold", 9000, 3)
    assert spec.hold_s == 3.0 and isinstance(spec.hold_s, float)


def test_the_declaration_gives_the_schema_fragment_with_unit_range_and_default(
        site: Path) -> None:
    schema = json.loads(handshake(["schema"], pythonpath=site).stdout)
    props = schema["$defs"]["grip_hold"]["properties"]
    assert props["hold_s"] == {"type": "number", "description": "seconds to hold (s)",
                               "exclusiveMinimum": 0, "maximum": 60, "default": 2.0}
    assert props["level"]["minimum"] == 0 and props["level"]["maximum"] >= 12000


@pytest.mark.parametrize(("body", "where", "expected"), [
    ("    hold_s: 61\n", ":5:13:", "hold_s is 61"),
    ("    repeats: 0\n", ":5:14:", "repeats is 0"),
    ("    level: 13000\n", ":5:12:", "is 13000, above safety.q_max"),
    ("    hold_s: 1.0\n    rest_s: 2\n", ":6:13:", "rest_s 2 is longer than the 1 s hold"),
])
def test_a_bad_value_is_refused_at_file_line_col(body: str, where: str, expected: str,
                                                  site: Path, tmp_path: Path) -> None:
    protocol = tmp_path / "grip.yaml"
    protocol.write_text(PROTOCOL.format(body=body))
    proc = handshake(["validate", str(protocol)], pythonpath=site)
    assert proc.returncode == 2, proc.stdout
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr  # one cause, one error
    assert lines[0].startswith(f"{protocol}{where}") and expected in lines[0], lines[0]


def test_the_one_screen_kind_in_the_docs_is_this_module() -> None:
    docs = (ROOT / "docs" / "plugins.md").read_text()
    assert f"```python\n{SOURCE.read_text().rstrip()}\n```" in docs
    assert len(SOURCE.read_text().splitlines()) <= 50  # one screen
