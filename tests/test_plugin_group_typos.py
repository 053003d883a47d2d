"""A package whose entry point sits in a ``handshake.*`` group nothing reads (a typo such as
``handshake.sensor``) is named: `handshake plugins` warns about it, and a rig naming a driver
that is not installed says "unknown driver", what is installed, and points at that package."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.plugin_dists import ROOT, handshake, make_dist


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_dist(tmp_path_factory.mktemp("typo-site"), "handshake-typo", {
        "handshake.sensor": {"strain2": "typoboard:KIND"}},
        {"typoboard.py": "KIND = None\n"}, version="0.1.0")


def test_handshake_plugins_warns_of_an_entry_point_in_an_unknown_group(site: Path) -> None:
    for args in (["plugins"], ["plugins", "--json"]):
        proc = handshake(args, pythonpath=site)
        assert proc.returncode == 0, proc.stderr
        assert "warning: package 'handshake-typo' declares the entry point 'strain2 = " \
               "typoboard:KIND' in the group 'handshake.sensor'" in proc.stderr, proc.stderr
        assert "(did you mean 'handshake.sensors'?)" in proc.stderr, proc.stderr


def test_an_unknown_driver_in_a_rig_names_what_is_installed_and_the_near_miss_group(
        site: Path, tmp_path: Path) -> None:
    rig = tmp_path / "rig.yaml"
    rig.write_text((ROOT / "rigs" / "sim.yaml").read_text().replace(
        "driver: fsr_board", "driver: strain2"))
    proc = handshake(["validate", str(rig)], pythonpath=site)
    assert proc.returncode == 2, proc.stderr
    assert "devices.sensors.driver: unknown driver 'strain2'; installed: fsr_board" \
        in proc.stderr, proc.stderr
    assert "note: package 'handshake-typo' declares the entry point 'strain2" in proc.stderr
    assert "did you mean 'handshake.sensors'?" in proc.stderr
    assert "Traceback" not in proc.stderr
