"""A bad plug-in is refused with one line naming its package, exit code 2, before any protocol
is read or any port opens: one that fails to import, takes a name already taken, brings a
schema that is not JSON Schema, or a handler without the methods a trial needs."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.plugin_dists import ROOT, handshake, make_dist

KIND_TEMPLATE = '''
from orchestrator.phases.base import TrialHandler
from orchestrator.phases.kind import PhaseKind
from orchestrator.control.modes import OpenHand


class Handler(TrialHandler):
{handler_body}


class Kind(PhaseKind):
    name = {name!r}
    spec = dict
    handler = Handler

    def properties(self):
        return {properties}


KIND = Kind()
'''
GOOD_HANDLER = "    def start(self, t):\n        return OpenHand()\n"


def _kind_module(name: str = "mykind", handler_body: str = GOOD_HANDLER,
                 properties: str = "{}") -> str:
    return KIND_TEMPLATE.format(name=name, handler_body=handler_body, properties=properties)


CASES = {
    "fails to import": ({"badimport.py": "import no_such_module_anywhere\n"},
                        "badimport:KIND", "failed to import (ModuleNotFoundError"),
    "duplicates a built-in": ({"dupkind.py": _kind_module("step")}, "dupkind:KIND",
                              "phase kind 'step' is already defined by 'handshake-orchestrator'"),
    "has an invalid schema": ({"badschema.py": _kind_module(
        properties='{"levels": {"type": "lists-of-things"}}')}, "badschema:KIND",
        "its schema is not valid JSON Schema"),
    "lacks a handler method": ({"nostart.py": _kind_module(handler_body="    pass\n")},
                               "nostart:KIND", "handler Handler lacks start"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_bad_plug_in_is_refused_with_its_package_named_and_exit_2(case: str,
                                                                    tmp_path: Path) -> None:
    modules, target, expected = CASES[case]
    # the entry point's name is the kind's: a mismatch is refused on its own (tested below)
    ep_name = {"dupkind:KIND": "step"}.get(target, "mykind")
    site = make_dist(tmp_path / "site", "bad-lab-plugin",
                     {"handshake.phases": {ep_name: target}}, modules)
    sessions = tmp_path / "sessions"
    for args in (["validate", str(ROOT / "protocols" / "step.yaml")],
                 ["dry-run", str(ROOT / "protocols" / "step.yaml"), "--sessions", str(sessions)],
                 ["plugins"]):
        proc = handshake(args, pythonpath=site)
        assert proc.returncode == 2, (args, proc.stdout, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
        assert "plug-in package 'bad-lab-plugin'" in lines[0] and expected in lines[0], lines[0]
    assert not sessions.exists(), "a refused plug-in must stop the run before the session"


def test_two_plug_ins_with_the_same_controller_type_name_are_refused(tmp_path: Path) -> None:
    source = ("from orchestrator.control.controllers import FAMILY\n"
              "import dataclasses\nTYPE = dataclasses.replace(FAMILY, name='twin')\n")
    site = tmp_path / "site"
    make_dist(site, "lab-a", {"handshake.controllers": {"twin": "twin_a:TYPE"}},
              {"twin_a.py": source})
    make_dist(site, "lab-b", {"handshake.controllers": {"twin": "twin_b:TYPE"}},
              {"twin_b.py": source})
    proc = handshake(["schema"], pythonpath=site)
    assert proc.returncode == 2
    assert "controller type 'twin' is already defined by 'lab-a'" in proc.stderr
    assert "plug-in package 'lab-b'" in proc.stderr


def test_two_plug_ins_with_the_same_phase_kind_name_are_refused(tmp_path: Path) -> None:
    site = tmp_path / "site"
    # entry points are read sorted by name, then package: lab-a's comes first and takes it
    make_dist(site, "lab-a", {"handshake.phases": {"twin": "twin_kind_a:KIND"}},
              {"twin_kind_a.py": _kind_module("twin")})
    make_dist(site, "lab-b", {"handshake.phases": {"twin": "twin_kind_b:KIND"}},
              {"twin_kind_b.py": _kind_module("twin")})
    proc = handshake(["plugins"], pythonpath=site)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "plug-in package 'lab-b'" in lines[0], lines[0]
    assert "phase kind 'twin' is already defined by 'lab-a'" in lines[0], lines[0]
