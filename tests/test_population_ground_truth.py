"""Ground truth stays recoverable: participants simulated with known parameters, and the
analysis (the same code as ``handshake analyze``) finds those parameters again."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hardware.fsr.model import OriginCubic
from orchestrator.analysis import report
from orchestrator.protocol import load_protocol
from orchestrator.simulation.fast_study import dataset
from orchestrator.simulation.fastsim import FastSession, World
from orchestrator.simulation.participant import ParticipantProfile

ROOT = Path(__file__).resolve().parents[1]
# a hand stiffer than the thesis's: the analysis must find this map, not (4.6)
TRUE_MAP = OriginCubic(0.025, -3.3, 180.0)
STEADY = dict(tremor_rel=0.0, drift_rel=0.0, fatigue_per_min=0.0)


def _profile(pid: str, **changes) -> ParticipantProfile:
    return dataclasses.replace(ParticipantProfile(participant_id=pid, seed=11), **changes)


def _run(protocol: str, profile: ParticipantProfile, world: World = World(), **kw):  # noqa: B008
    fs = FastSession(load_protocol(ROOT / "protocols" / protocol), profile, world, **kw)
    fs.q0 = profile.q0  # the true q0: only the quantity under test is left to recover
    return fs.run()


def test_the_force_map_is_recovered_within_5_percent():
    # participants who mirror exactly: the palm reads what the robot applies (gain 0.9 plus
    # the fingers' 0.1 press), with almost no preload
    world = World(force_map=TRUE_MAP, palm_preload_n=0.02)
    runs = [_run("pseudorandom.yaml", _profile(f"G{i}", q0=q0, mirror_gain=0.9, **STEADY),
                 world, repeats_cap=1)
            for i, q0 in enumerate((8500, 10000, 12000))]
    res = report.analyse(dataset(runs))
    fit = res.force_map.cubic
    F = np.linspace(5.0, 40.0, 36)
    err = np.abs(np.array([fit(f) for f in F]) / np.array([TRUE_MAP(f) for f in F]) - 1)
    assert err.max() < 0.05, f"fitted {res.force_map.coefficients} vs true {TRUE_MAP}"


def test_each_preferred_delay_is_recovered_within_10_ms():
    preferred = {"D1": 0.06, "D2": 0.10, "D3": 0.15, "D4": 0.22}
    runs = [_run("delay_preference.yaml", _profile(pid, preferred_delay_s=d, delay_jnd_s=0.006))
            for pid, d in preferred.items()]
    found = report.analyse(dataset(runs)).summary["preferred_delay"]["by_participant"]
    for pid, d in preferred.items():
        assert found[pid]["delay_s"] == pytest.approx(d, abs=0.010)


def test_participants_are_ranked_by_their_force_scale():
    scales = {"S1": 1.4, "S2": 0.5, "S3": 2.0, "S4": 0.75, "S5": 1.0}
    runs = [_run("user_study.yaml", _profile(pid, force_scale=s))
            for pid, s in scales.items()]
    by_p = report.analyse(dataset(runs)).summary["handshakes"]["by_participant"]
    ranked = sorted(scales, key=lambda p: by_p[p]["mean_force_n"])
    assert ranked == sorted(scales, key=scales.get)
