"""Synthetic recordings with known ground truth: for the analysis tests, the analysis
benchmark (bench/analysis.py), and for trying ``handshake analyze`` without a rig.

Writes both formats: session folders (docs/design.md "Session folder", "Trial CSV") and the
original ROS rig's files (docs/design.md "Legacy files"). Every generator returns what the
analysis must find.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.signal import lfilter

from hardware.fsr.model import FsrConversion, OriginCubic
from orchestrator.analysis.readers import TRIAL_COLUMNS
from orchestrator.protocol.registry import Registry, or_installed

#: ground-truth force map (F_r [N] -> q_ref - q0 [ticks]); deliberately not the thesis's
TRUE_FORCE_MAP = OriginCubic(0.025, -3.2, 170.0)
#: ground-truth FSR calibration (gram-force sum -> N); deliberately not the thesis's
TRUE_FSR_CUBIC = OriginCubic(2.5e-9, -1.6e-5, 0.045)
RATE_HZ = 100.0
RAMP_TICKS_PER_S = 40000.0


# ------------------------------------------------------------------ original ROS rig format
def legacy_rows(rng: np.random.Generator, n_handshakes: int, min_rows: int = 800,
                max_rows: int = 4000) -> tuple[np.ndarray, dict]:
    """One file's rows (FSR1, FSR2, FSR3, q_ref, current) and its truth."""
    blocks, durations, means, sums, n = [], [], [], 0.0, 0
    for k in range(n_handshakes):
        rows = int(rng.integers(min_rows, max_rows + 1))
        level = rng.uniform(5, 40)
        f1 = np.round(np.abs(level * 0.55 + rng.normal(0, 1.0, rows)) + 0.1, 4)
        f2 = np.round(np.abs(level * 0.45 + rng.normal(0, 1.0, rows)) + 0.1, 4)
        f3 = np.round(np.abs(rng.normal(0.5, 0.2, rows)), 4)
        q = np.round(rng.uniform(8000, 15000) + rng.normal(0, 30, rows))
        cur = np.round(rng.uniform(100, 600, rows))
        blocks.append(np.column_stack([f1, f2, f3, q, cur]))
        if k < n_handshakes - 1:
            blocks.append(np.zeros((1, 5)))
        durations.append(rows / 1000.0)
        means.append(float(np.mean(f1 + f2)))
        sums += float(np.sum(f1 + f2))
        n += rows
    arr = np.vstack(blocks) if blocks else np.zeros((0, 5))
    return arr, {"count": n_handshakes, "durations_s": durations, "mean_force_n": means,
                 "force_sum": sums, "n_contact": n}


def format_legacy(arr: np.ndarray) -> str:
    """Rows as the ROS rig wrote them: ', ' separated, no header."""
    return "".join(f"{a:.4f}, {b:.4f}, {c:.4f}, {q:.0f}, {i:.0f}\n" for a, b, c, q, i in arr)


def write_legacy_study(root: Path, participants: list[str], controllers: int = 5,
                       repetitions: int = 3, handshakes: tuple[int, int] = (3, 9),
                       seed: int = 1, rows: tuple[int, int] = (800, 4000)) -> dict:
    """Folders 1..controllers, id_<participant>_n<k>.csv; truth keyed by (C<k>, p, rep)."""
    rng = np.random.default_rng(seed)
    truth = {}
    for c in range(1, controllers + 1):
        (root / str(c)).mkdir(parents=True, exist_ok=True)
        for p in participants:
            for rep in range(1, repetitions + 1):
                arr, t = legacy_rows(rng, int(rng.integers(*handshakes, endpoint=True)), *rows)
                (root / str(c) / f"id_{p}_n{rep}.csv").write_text(format_legacy(arr))
                truth[(f"C{c}", p, rep)] = t
    return truth


# ------------------------------------------------------------------ session format
def _trial_text(columns: dict[str, np.ndarray], phase: str, trial: int, controller: str,
                extra: tuple[str, ...] = ()) -> str:
    names = list(TRIAL_COLUMNS) + list(extra)
    n = len(columns["t"])
    strings = {"phase": phase, "trial": str(trial), "controller": controller}
    cols = []
    for name in names:
        if name in strings:
            cols.append([strings[name]] * n)
        elif name == "F_r" and name not in columns:
            cols.append([""] * n)
        else:
            v = columns.get(name, np.zeros(n))
            ints = name in ("contact", "seq", "q_output", "q_ref") or name.endswith("_raw") \
                or name == "current_mA"
            cols.append([f"{x:.0f}" for x in v] if ints else [f"{x:.6g}" for x in v])
    lines = [",".join(names)] + [",".join(r) for r in zip(*cols, strict=True)]
    return "\n".join(lines) + "\n"


def _fill(F_h: np.ndarray, q_ref: np.ndarray, contact: np.ndarray) -> dict[str, np.ndarray]:
    n = len(F_h)
    f1 = F_h * 0.6
    return {"FSR1": f1, "FSR2": F_h - f1, "FSR3": 0.1 * F_h, "q_output": q_ref, "q_ref": q_ref,
            "t": np.arange(n) / RATE_HZ, "F_h": F_h, "contact": contact.astype(float),
            "current_mA": 200 * contact, "seq": np.arange(n) % 65536}


def user_study_trial(rng: np.random.Generator, n_handshakes: int) -> tuple[dict, dict]:
    """Contact runs with gaps between; truth: count, durations, per-handshake mean F_h."""
    F, c, durations, means = [np.zeros(50)], [np.zeros(50, bool)], [], []
    for _ in range(n_handshakes):
        n = int(rng.integers(80, 400))
        level = rng.uniform(8, 35)
        f = np.abs(level + rng.normal(0, 2.0, n)) + 0.2
        F.append(f)
        c.append(np.ones(n, bool))
        gap = int(rng.integers(30, 200))
        F.append(np.zeros(gap))
        c.append(np.zeros(gap, bool))
        durations.append(n / RATE_HZ)
        means.append(float(f.mean()))
    F_h, contact = np.concatenate(F), np.concatenate(c)
    q = np.where(contact, 12000.0, 0.0)
    return _fill(F_h, q, contact), {"count": n_handshakes, "durations_s": durations,
                                   "mean_force_n": means, "force_sum": float(F_h.sum()),
                                   "n_contact": int(contact.sum())}


def step_levels_trial(rng: np.random.Generator, levels: list[float], q0: float,
                      hold_s: float = 3.0, lag_s: float = 0.25, noise_n: float = 0.4,
                      force_map: OriginCubic = TRUE_FORCE_MAP) -> dict:
    """q_ref = 0, then each level for hold_s (rate-limited ramps), then 0; the participant
    squeezes back F_r = force_map^-1(q_ref - q0) through a first-order lag, plus noise."""
    pad = int(RATE_HZ)
    target_q = np.concatenate([np.zeros(pad)] + [np.full(int(hold_s * RATE_HZ), lv)
                                                 for lv in levels] + [np.zeros(pad)])
    q = np.empty_like(target_q)
    step = RAMP_TICKS_PER_S / RATE_HZ
    cur = 0.0
    for i, goal in enumerate(target_q):
        cur += float(np.clip(goal - cur, -step, step))
        q[i] = cur
    closures, where = np.unique(q, return_inverse=True)
    want = np.array([force_map.inverse(v - q0, 200.0) if v > q0 else 0.0
                     for v in closures])[where]
    alpha = 1.0 - np.exp(-1.0 / (RATE_HZ * lag_s))
    F = lfilter([alpha], [1.0, alpha - 1.0], want)  # first-order lag
    F_h = np.abs(F + rng.normal(0, noise_n, len(F)) * (F > 0.05))
    return _fill(F_h, q, F_h > 0.1)


@dataclass
class SessionTruth:
    """What one synthetic session holds."""

    path: Path
    participant: str
    q0: float
    handshakes: dict[int, dict] = field(default_factory=dict)  # trial index -> truth
    controllers: dict[int, str] = field(default_factory=dict)
    preferred_delay_s: float | None = None


def write_session(root: Path, participant: str, q0: float, *, seed: int = 0,
                  controllers: tuple[str, ...] = (), repetitions: int = 0,
                  handshakes: tuple[int, int] = (4, 10), pseudorandom: list[float] | None = None,
                  pseudorandom_repeats: int = 0, step_repeats: int = 0,
                  responses: dict[str, list[list[int]]] | None = None,
                  delay_s: float | None = None, delay_in_manifest: bool = False,
                  fsr_calibration_rows: int = 0, reg: Registry | None = None) -> SessionTruth:
    """A session folder; what is in it is chosen by the arguments."""
    rng = np.random.default_rng(seed)
    # the trials are of the thesis's experiments: found by section and role
    kinds = or_installed(reg)
    step_kind, pseudorandom_kind = kinds.thesis_kind("4.2"), kinds.thesis_kind("4.3")
    fsr_kind, user_study_kind = kinds.kinds("fsr")[0], kinds.kinds("handshakes")[0]
    folder = root / participant / "20260101T000000Z-study"
    folder.mkdir(parents=True)
    truth = SessionTruth(folder, participant, q0)
    schedule: list[dict] = []

    def add(kind: str, columns: dict, controller: str = "", extra: tuple[str, ...] = ()) -> int:
        index = len(schedule) + 1
        schedule.append({"index": index, "phase": kind, "kind": kind,
                         **({"controller": controller} if controller else {})})
        name = f"{index:02d}-{kind}" + (f"-{controller}" if controller else "") + ".csv"
        (folder / name).write_text(_trial_text(columns, kind, index, controller, extra))
        return index

    for _ in range(step_repeats):
        add(step_kind, step_levels_trial(rng, [8000, 15000], q0))
    for _ in range(pseudorandom_repeats):
        add(pseudorandom_kind, step_levels_trial(rng, list(pseudorandom or []), q0))
    if fsr_calibration_rows:
        conv = FsrConversion()
        grams = np.abs(np.sin(np.arange(fsr_calibration_rows) / 40.0)) * 1200.0
        c1 = np.array([conv.counts_for_gram_force(g * 0.55) for g in grams])
        c2 = np.array([conv.counts_for_gram_force(g * 0.45) for g in grams])
        x = np.array([conv.gram_force(int(a)) + conv.gram_force(int(b)) for a, b in zip(c1, c2,
                                                                                       strict=True)])
        load = np.array([TRUE_FSR_CUBIC(v) for v in x]) + rng.normal(0, 0.05, len(x))
        cols = _fill(np.zeros(len(x)), np.zeros(len(x)), np.zeros(len(x), bool))
        cols.update(FSR1_raw=c1, FSR2_raw=c2, load_cell_N=load)
        add(fsr_kind, cols, extra=("load_cell_N",))
    order = [c for _ in range(repetitions) for c in rng.permutation(list(controllers))]
    for c in order:
        cols, t = user_study_trial(rng, int(rng.integers(*handshakes, endpoint=True)))
        i = add(user_study_kind, cols, c)
        truth.handshakes[i], truth.controllers[i] = t, c
    manifest = {"participant": participant, "protocol_name": "study", "seed": seed,
                "schedule": schedule, "q0": q0, "status": "completed"}
    journal = [{"t": 0.0, "utc": "2026-01-01T00:00:00Z", "source": "machine",
                "event": "session_started"}]
    if delay_s is not None:
        truth.preferred_delay_s = delay_s
        if delay_in_manifest:
            manifest["preferred_delay_s"] = delay_s
        else:
            journal.append({"t": 5.0, "utc": "2026-01-01T00:00:05Z", "source": "operator",
                            "event": "delay_chosen", "delay_s": delay_s + 0.05})
            journal.append({"t": 9.0, "utc": "2026-01-01T00:00:09Z", "source": "operator",
                            "event": "delay_chosen", "delay_s": delay_s})
    (folder / "manifest.json").write_text(json.dumps(manifest))
    (folder / "journal.jsonl").write_text("".join(json.dumps(e) + "\n" for e in journal))
    if responses is not None:
        lines = ["participant,trial,controller,Q1,Q2,Q3,Q4,Q5,time_utc"]
        for c, answers in responses.items():
            for k, a in enumerate(answers):
                lines.append(f"{participant},{k + 1},{c},{','.join(map(str, a))},"
                             "2026-01-01T00:10:00Z")
        (folder / "responses.csv").write_text("\n".join(lines) + "\n")
    return truth


def pseudorandom_levels(count: int = 44, q_min: float = 4000, q_max: float = 17000,
                        seed: int = 44) -> list[float]:
    """The same shuffled references for every participant (a fixed seed)."""
    levels = np.round(np.linspace(q_min, q_max, count))
    return [float(v) for v in np.random.default_rng(seed).permutation(levels)]


def likert_answers(rng: np.random.Generator, controllers: tuple[str, ...], repetitions: int,
                   effect: dict[str, float]) -> dict[str, list[list[int]]]:
    """Random 1..7 answers to Q1..Q5, shifted per controller by ``effect``."""
    out = {}
    for c in controllers:
        base = 4 + effect.get(c, 0.0)
        out[c] = [[int(np.clip(round(base + rng.normal(0, 1.2)), 1, 7)) for _ in range(5)]
                  for _ in range(repetitions)]
    return out


# ------------------------------------------------------------------ an original-rig tree
@dataclass
class RigFile:
    """One original-rig file as written: its stretches of contact (rows each) and whether
    the file ends with the separator row after its last stretch."""

    path: Path
    stretches: list[np.ndarray]  # each (rows, 5): FSR1, FSR2, FSR3, q_ref, current
    terminated_last: bool


def _stretch(rng: np.random.Generator, rows: int, current: float | None = None) -> np.ndarray:
    level = rng.uniform(5, 40)
    f1 = np.round(np.abs(level * 0.55 + rng.normal(0, 1.0, rows)) + 0.1, 4)
    f2 = np.round(np.abs(level * 0.45 + rng.normal(0, 1.0, rows)) + 0.1, 4)
    f3 = np.round(np.abs(rng.normal(0.5, 0.2, rows)), 4)
    q = np.round(rng.uniform(8000, 15000) + rng.normal(0, 30, rows))
    cur = np.full(rows, current) if current is not None else np.round(rng.uniform(100, 600, rows))
    return np.column_stack([f1, f2, f3, q, cur])


def unclamp(stretch: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The original rig's references as it wrote them, unclamped: q_ref = -20 on the idle
    rows at a stretch's start (the node's rest reference), and above the hand's 19000 ticks
    where a strong grip asked for more than the hand can close (the hand clamped them)."""
    out = stretch.copy()
    rows = len(out)
    if rng.random() < 0.5:
        out[: max(1, rows // 10), 3] = -20.0
    if rows > 20 and rng.random() < 0.5:
        a = int(rng.integers(rows // 4, rows // 2))
        out[a: a + rows // 4, 3] = np.round(rng.uniform(19001, 21000, len(out[a: a + rows // 4])))
        out[a: a + rows // 4, :2] += 4.0  # a strong grip: the part dropping it would lose
    return out


def write_rig_file(path: Path, rng: np.random.Generator, n: int, terminated_last: bool,
                   current: float | None = None,
                   unclamped: np.random.Generator | None = None) -> RigFile:
    """A file of ``n`` stretches, some of them 1-10 ms fragments, separated by one all-zero
    row each; the last separator is missing unless ``terminated_last``. With ``unclamped``
    (its own generator, so the tree is otherwise the same) references are written unclamped
    (:func:`unclamp`)."""
    stretches = []
    for _ in range(n):
        kind = rng.random()
        rows = (int(rng.integers(1, 11)) if kind < 0.2 else int(rng.integers(20, 150))
                if kind < 0.35 else int(rng.integers(300, 3000)))
        stretch = _stretch(rng, rows, current)
        stretches.append(stretch if unclamped is None else unclamp(stretch, unclamped))
    blocks = []
    for k, s in enumerate(stretches):
        blocks.append(s)
        if k < n - 1 or terminated_last:
            blocks.append(np.zeros((1, 5)))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(format_legacy(np.vstack(blocks)))
    return RigFile(path, stretches, terminated_last)


def write_rig_tree(ctrl: Path, participants: list[str], repetitions: int = 2,
                   seed: int = 5, unclamped: bool = False) -> dict[str, list[RigFile]]:
    """``ctrl/<1-5>/id_<p>_n<k>.csv``, ``ctrl/1/delays/id_<p>_n<k>.csv`` (a constant fifth
    column), ``ctrl/find_q0.csv`` and stray files, as the original rig left them; with
    ``unclamped`` the trials' references too (q_ref = -20 idle, above 19000 in strong grips)."""
    rng = np.random.default_rng(seed)
    wild = np.random.default_rng(seed + 1) if unclamped else None
    out: dict[str, list[RigFile]] = {"trials": [], "delays": []}
    for c in range(1, 6):
        for p in participants:
            for rep in range(1, repetitions + 1):
                out["trials"].append(write_rig_file(
                    ctrl / str(c) / f"id_{p}_n{rep}.csv", rng, int(rng.integers(3, 9)),
                    terminated_last=bool(rng.random() < 0.7), unclamped=wild))
    for p in participants:
        for k in (1, 2):
            out["delays"].append(write_rig_file(
                ctrl / "1" / "delays" / f"id_{p}_n{k}.csv", rng, int(rng.integers(2, 6)),
                terminated_last=True, current=-1.3e6))
    (ctrl / "find_q0.csv").write_text("".join(f"{q}, {f:.3f}\n" for q, f in
                                              zip(range(0, 12000, 500), rng.random(24),
                                                  strict=True)))
    (ctrl / "notes.txt").write_text("participant 4 sneezed\n")
    (ctrl / "1" / "old_run.csv").write_text("1.0, 2.0, 0.0, 9000, 300\n")
    (ctrl / "6").mkdir()
    (ctrl / "6" / "id_1_n1.csv").write_text("1.0, 2.0, 0.0, 9000, 300\n")
    return out


# ------------------------------------------------------------------ an FSR calibration
def write_fsr_calibration(path: Path, *, saturation_gf: float = 1000.0,
                          max_load_n: float = 90.0, seconds: float = 120.0,
                          seed: int = 3) -> float:
    """A calibration CSV (``FSR1_raw, FSR2_raw, load_cell_N``, 100 Hz) of a palm pressed
    from 0 to ``max_load_n`` and back every 20 s, its sensors read through the simulator's
    inverse chain with ``TRUE_FSR_CUBIC`` and each clipped at ``saturation_gf``. Returns the
    load (N) above which the first sensor is saturated."""
    import random

    from hardware.sim.fsr_physics import InverseFsrChain

    chain = InverseFsrChain(FsrConversion(), TRUE_FSR_CUBIC, saturation_gf=saturation_gf)
    rng = np.random.default_rng(seed)
    adc = random.Random(seed)
    t = np.arange(0.0, seconds, 1.0 / RATE_HZ)
    load = np.clip(max_load_n / 2 * (1 - np.cos(2 * np.pi * t / 20.0))
                   + rng.normal(0, 0.3, len(t)), 0.0, None)
    share1 = 0.53
    lines = ["FSR1_raw,FSR2_raw,load_cell_N"]
    for f in load:
        c1, c2, _c3 = chain.counts(float(f), share1, 0.1, 1.0, adc)
        lines.append(f"{c1},{c2},{round(f, 1):.1f}")
    path.write_text("\n".join(lines) + "\n")
    return TRUE_FSR_CUBIC(saturation_gf / share1)
