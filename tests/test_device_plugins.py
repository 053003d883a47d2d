"""Device plug-ins (orchestrator.devices): the handshake.hands and handshake.sensors entry
points join the built-in softhand and fsr_board; a broken one is refused in one line naming
its package before any port opens; `handshake plugins` lists the devices and `handshake
emulate NAME` runs a plug-in device's own emulator."""

from __future__ import annotations

import contextlib
import importlib
import io
import json
import os
import select
import sys
import tty
from collections.abc import Iterator
from pathlib import Path

import pytest

from orchestrator.devices import HAND_GROUP, SENSOR_GROUP, build_device_registry
from orchestrator.protocol.registry import PluginError
from tests.plugin_dists import ROOT, handshake, make_dist

STEP = str(ROOT / "protocols" / "step.yaml")

_FAKE_HAND = '''
from orchestrator.api import Emulator, HandKind, Param
from orchestrator.devices import softhand

KIND = HandKind(name="{name}", description="a lab's own hand", open=softhand.KIND.open,
                guardian_open=softhand.KIND.guardian_open, settings={settings},
                emulator=Emulator(register=lambda: None, sim_url=lambda w, s: "",
                                  command=("fakeemu",)), requires_api="{api}")
'''
_FAKE_EMULATOR = 'import sys\nprint("/dev/pts/fake", *sys.argv[1:], flush=True)\n'


def _hand_module(name: str = "fake_hand", settings: str = "softhand.KIND.settings",
                 api: str = "1.0") -> str:
    return _FAKE_HAND.format(name=name, settings=settings, api=api)


@contextlib.contextmanager
def _installed(site: Path) -> Iterator[None]:
    """``site``'s distributions visible to importlib.metadata in this process."""
    sys.path.insert(0, str(site))
    importlib.invalidate_caches()
    try:
        yield
    finally:
        sys.path.remove(str(site))
        for mod in ("fakehand", "brokenhand", "fakeemu"):
            sys.modules.pop(mod, None)
        importlib.invalidate_caches()


CASES = {
    "fails to import": ({"brokenhand.py": "import no_such_driver_library\n"},
                        HAND_GROUP, "fake_hand", "brokenhand:KIND",
                        "failed to import (ModuleNotFoundError"),
    "names another kind": ({"fakehand.py": _hand_module()}, HAND_GROUP, "other_name",
                           "fakehand:KIND", "names an object called 'fake_hand'"),
    "is not a kind": ({"fakehand.py": "KIND = type('K', (), {'name': 'fake_hand'})()\n"},
                      HAND_GROUP, "fake_hand", "fakehand:KIND", "is not a HandKind"),
    "needs a newer API": ({"fakehand.py": _hand_module(api="1.99")}, HAND_GROUP, "fake_hand",
                          "fakehand:KIND", "requires handshake API 1.99"),
    "takes a built-in's name": ({"fakehand.py": _hand_module(name="softhand")}, HAND_GROUP,
                                "softhand", "fakehand:KIND", "already defined by "
                                "'handshake-orchestrator'"),
    "leaves a setting unnamed": ({"fakehand.py": _hand_module(settings="(Param('speed'),)")},
                                 HAND_GROUP, "fake_hand", "fakehand:KIND",
                                 "each Param with its own name="),
    "is a hand under sensors": ({"fakehand.py": _hand_module()}, SENSOR_GROUP, "fake_hand",
                                "fakehand:KIND", "is not a SensorKind"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_malformed_device_plug_in_is_refused_naming_its_package(case: str,
                                                                  tmp_path: Path) -> None:
    modules, group, ep_name, target, expected = CASES[case]
    site = make_dist(tmp_path, "lab-device", {group: {ep_name: target}}, modules)
    with _installed(site), pytest.raises(PluginError) as err:
        build_device_registry()
    assert str(err.value).startswith("plug-in package 'lab-device': "), err.value
    assert expected in str(err.value), err.value


@contextlib.contextmanager
def _listening_pty() -> Iterator[tuple[int, str]]:
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        yield master, os.ttyname(slave)
    finally:
        os.close(master)
        os.close(slave)


def test_a_broken_device_plug_in_is_refused_in_one_line_before_any_port_opens(
        tmp_path: Path) -> None:
    site = make_dist(tmp_path / "site", "lab-device", {SENSOR_GROUP: {
        "fake_board": "brokenhand:KIND"}}, {"brokenhand.py": "import no_such_driver_library\n"})
    sessions = tmp_path / "sessions"
    with _listening_pty() as (hand_master, hand_path), _listening_pty() as (
            board_master, board_path):
        for args in (["validate", STEP],
                     ["dry-run", STEP, "--participant", "P01", "--sessions", str(sessions)],
                     ["run", STEP, "--participant", "P01", "--hand", hand_path, "--sensors",
                      board_path, "--sessions", str(sessions)],
                     ["emulate", "qb-hand"],
                     ["plugins"]):
            proc = handshake(args, pythonpath=site)
            assert proc.returncode == 2, (args, proc.stdout, proc.stderr)
            lines = proc.stderr.strip().splitlines()
            assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
            assert "plug-in package 'lab-device'" in lines[0], lines[0]
            assert "failed to import (ModuleNotFoundError" in lines[0], lines[0]
            assert "/dev/" not in proc.stdout, "the emulator must not have started"
        heard = select.select([hand_master, board_master], [], [], 0)[0]
        assert heard == [], "a port was written to before the plug-in was refused"
    assert not sessions.exists(), "a refused plug-in must stop the run before the session"


def test_emulate_of_a_broken_plug_in_device_names_the_package_not_invalid_choice(
        tmp_path: Path) -> None:
    site = make_dist(tmp_path / "site", "lab-device", {SENSOR_GROUP: {
        "fake_board": "brokenhand:KIND"}}, {"brokenhand.py": "import no_such_driver_library\n"})
    proc = handshake(["emulate", "fake_board", "--rate", "5"], pythonpath=site)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith("handshake emulate: plug-in package 'lab-device'"), line
    assert "failed to import (ModuleNotFoundError" in line and "invalid choice" not in line


def test_handshake_plugins_lists_the_built_in_devices() -> None:
    from orchestrator.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["plugins", "--json"]) == 0
    rows = json.loads(out.getvalue())
    core = {(r["name"], r["what"]) for r in rows if r["package"] == "handshake-orchestrator"}
    assert {("softhand", "hand driver"), ("fsr_board", "force sensor")} <= core
    assert all(r["description"] for r in rows)


def test_a_plug_in_device_is_listed_and_its_emulator_runs_as_handshake_emulate_name(
        tmp_path: Path) -> None:
    site = make_dist(tmp_path, "lab-device", {HAND_GROUP: {"fake_hand": "fakehand:KIND"}},
                     {"fakehand.py": _hand_module(), "fakeemu.py": _FAKE_EMULATOR})
    listed = handshake(["plugins", "--json"], pythonpath=site)
    assert listed.returncode == 0, listed.stderr
    rows = [{k: r[k] for k in ("name", "what", "package", "version", "description")}
            for r in json.loads(listed.stdout)]
    assert {"name": "fake_hand", "what": "hand driver", "package": "lab-device",
            "version": "1.0", "description": "a lab's own hand"} in rows
    helped = handshake(["emulate", "--help"], pythonpath=site)
    assert "fake_hand" in helped.stdout and "lab-device" in helped.stdout, helped.stdout
    served = handshake(["emulate", "fake_hand", "--rate", "50"], pythonpath=site)
    assert served.returncode == 0, served.stderr
    assert served.stdout.splitlines()[0] == "/dev/pts/fake --rate 50"
