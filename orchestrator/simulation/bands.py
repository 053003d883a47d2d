"""What a simulated study must look like to pass for the thesis's (6.1, 4.2-4.3.3), and
which of the thesis's effects it finds.

``figures(res)`` takes the numbers from an analysis ``Results``; ``check(figs, widen)`` says
band by band whether they fall in the thesis's bands (``widen`` multiplies every half-width,
and every ratio band's log, e.g. by sqrt(3) for a reduced-size study); ``effects(res, specs)``
says which effects the same tests find.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hardware.fsr.model import THESIS_FORCE_MAP
from orchestrator.protocol.registry import Registry, or_installed

if TYPE_CHECKING:  # only a type here: importing the analysis (scipy, statsmodels) costs ~0.8 s
    from orchestrator.analysis import report

ALPHA = 0.05


@dataclass(frozen=True)
class Band:
    """``value`` must be within ``centre +- half`` (``ratio``: within a factor of it)."""

    name: str
    centre: float
    half: float = 0.0
    ratio: float | None = None
    upper_only: bool = False  # a ceiling: value <= centre + half

    def contains(self, value: float | None, widen: float = 1.0) -> bool:
        if value is None or not math.isfinite(value):
            return False
        if self.ratio is not None:
            factor = self.ratio ** widen
            return self.centre / factor <= value <= self.centre * factor
        if self.upper_only:
            return value <= self.centre + self.half * widen
        return abs(value - self.centre) <= self.half * widen

    def describe(self) -> str:
        if self.ratio is not None:
            return f"{self.centre:g} within x{self.ratio:g}"
        if self.upper_only:
            return f"<= {self.centre + self.half:g}"
        return f"{self.centre:g} +- {self.half:g}"


LIKERT_THESIS = {("Q1", "C2"): 3.98, ("Q1", "C4"): 5.11, ("Q2", "C2"): 3.62, ("Q2", "C4"): 4.93,
                 ("Q3", "C2"): 3.36, ("Q3", "C4"): 5.18, ("Q3", "C5"): 4.76, ("Q5", "C2"): 3.09,
                 ("Q5", "C3"): 4.98}

BANDS: tuple[Band, ...] = (
    Band("handshakes per trial", 8.0, 1.0),
    Band("mean handshake duration (s)", 2.2, 0.2),
    Band("mean F_h (N)", 24.8, 2.5),
    Band("F_h C2 mean (N)", 19.0, 3.0),
    Band("F_h C3 mean (N)", 27.4, 3.0),
    Band("F_h C2 SD across participants (N)", 10.4, ratio=1.5),
    Band("F_h C3 SD across participants (N)", 19.9, ratio=1.5),
    *(Band(f"{q} {c} mean", m, 0.4) for (q, c), m in LIKERT_THESIS.items()),
    Band("Q4 highest controller mean (leader end)", 4.0, 0.0, upper_only=True),
    Band("step: share of F_h std removed at TW = 1 s (%)", 62.9, 10.0),
    Band("step: participants with F_h ~ 0 at 8000 (%)", 100.0, 50.0),
    Band("step: participants with F_h > 0 at 15000 (%)", 100.0, 0.0),
    Band("pseudorandom: force map's largest error over 5-40 N (%)", 0.0, 10.0,
         upper_only=True),
    Band("pseudorandom: std-vs-TW shape errors", 0.0, 0.0, upper_only=True),
    Band("preferred delay, population mean (ms)", 120.0, 20.0),
    Band("SD of participant means of F_h (N)", 14.0, 5.0),
)

#: the thesis's significant effects (6.1.1, 6.1.2), and Q4's "no significant pair"
THESIS_EFFECTS = ("F_h:C2-C3", "Q1:C2-C4", "Q2:C2-C4", "Q3:C2-C4", "Q3:C2-C5", "Q5:C2-C3")
NULL_EFFECTS = ("Q4:none",)
_EFFECT = re.compile(r"^(?P<measure>F_h|Q\d+):(?P<a>[A-Za-z0-9_]+)-(?P<b>[A-Za-z0-9_]+)$")


def parse_effect(text: str) -> tuple[str, str, str]:
    """``Q1:C2-C4`` -> ("Q1", "C2", "C4"); ``Q4:none`` -> ("Q4", "none", ""); else ValueError."""
    if re.fullmatch(r"Q\d+:none", text):
        return text.split(":")[0], "none", ""
    m = _EFFECT.match(text)
    if not m:
        raise ValueError(f"effect {text!r}: expected MEASURE:A-B, e.g. Q1:C2-C4 or F_h:C2-C3 "
                         "(or Q4:none for 'no significant pair')")
    return m["measure"], m["a"], m["b"]


def force_pairs(specs: list[str]) -> list[tuple[str, str]]:
    """The controller pairs of the F_h effects (for ``analyse(compare=...)``)."""
    out = []
    for s in specs:
        measure, a, b = parse_effect(s)
        if measure == "F_h":
            out.append((a, b))
    return out


def _q(res: report.Results, question: str, controller: str) -> float | None:
    for r in (res.summary.get("questionnaire") or {}).get("descriptive", []):
        if r["question"] == question and r["controller"] == controller:
            return r["M"]
    return None


def _sd(values: list[float]) -> float:
    return float(np.std(values, ddof=1)) if len(values) > 1 else float("nan")


def force_map_error(cubic: list[float] | None, lo: float = 5.0, hi: float = 40.0) -> float:
    """Largest relative difference (%) between a fitted map and the thesis's over [lo, hi] N."""
    if not cubic:
        return float("nan")
    F = np.linspace(lo, hi, 71)
    fit = cubic[0] * F**3 + cubic[1] * F**2 + cubic[2] * F
    ref = np.array([THESIS_FORCE_MAP(f) for f in F])
    return float(100 * np.max(np.abs(fit - ref) / ref))


def std_shape_errors(res: report.Results, reg: Registry | None = None) -> float:
    """How far the pseudorandom std-vs-TW curve is from the thesis's shape (Fig. 4.8): each
    rise between TW points is an error, and so is a curve that does not flatten (the fall
    over the second second larger than over the first)."""
    tr = res.transients.get(or_installed(reg).thesis_kind("4.3"))  # the pseudorandom trial
    if tr is None:
        return float("nan")
    curve = tr.mean_curve[np.isfinite(tr.mean_curve)]
    tws = tr.tws[: len(curve)]
    errors = int(np.sum(np.diff(curve) > 0.02 * curve[0]))
    first = curve[0] - np.interp(1.0, tws, curve)
    second = np.interp(1.0, tws, curve) - np.interp(2.0, tws, curve)
    return float(errors + (second >= first))


def figures(res: report.Results, reg: Registry | None = None) -> dict[str, float | None]:
    """Every band's figure from one simulated study's analysis (``reg``: the registry the
    study was simulated with; left out: the installed)."""
    kinds = or_installed(reg)
    s = res.summary
    h = s["handshakes"]
    fc: dict = next((c for c in s.get("force_comparison", [])
                     if (c["a"], c["b"]) == ("C2", "C3")), {})
    by_p = [v["mean_force_n"] for v in h["by_participant"].values()
            if v["mean_force_n"] is not None]
    figs: dict[str, float | None] = {
        "handshakes per trial": h["per_trial"],
        "mean handshake duration (s)": h["mean_duration_s"],
        "mean F_h (N)": h["mean_force_n"],
        "F_h C2 mean (N)": fc.get("mean_a"),
        "F_h C3 mean (N)": fc.get("mean_b"),
        "F_h C2 SD across participants (N)": fc.get("sd_a"),
        "F_h C3 SD across participants (N)": fc.get("sd_b"),
    }
    for (q, c) in LIKERT_THESIS:
        figs[f"{q} {c} mean"] = _q(res, q, c)
    q4 = [r["M"] for r in (s.get("questionnaire") or {}).get("descriptive", [])
          if r["question"] == "Q4"]
    figs["Q4 highest controller mean (leader end)"] = max(q4) if q4 else None
    step = kinds.thesis_kind("4.2")  # the thesis's step trial
    pseudorandom = kinds.thesis_kind("4.3")
    tr = (s.get("transient") or {}).get(step)
    figs["step: share of F_h std removed at TW = 1 s (%)"] = (
        100 * tr["share_removed"] if tr and tr["share_removed"] is not None else None)
    sm = res.step_means.get(step)
    if sm is not None:
        low = [r["mean_force_n"] for r in sm.rows if r["level"] == 8000]
        high = [r["mean_force_n"] for r in sm.rows if r["level"] == 15000]
        figs["step: participants with F_h ~ 0 at 8000 (%)"] = (
            100 * float(np.mean([f < 1.0 for f in low])) if low else None)
        figs["step: participants with F_h > 0 at 15000 (%)"] = (
            100 * float(np.mean([f > 1.0 for f in high])) if high else None)
    fm = s.get("force_map")
    figs["pseudorandom: force map's largest error over 5-40 N (%)"] = (
        force_map_error(fm["cubic"]) if fm else None)
    figs["pseudorandom: std-vs-TW shape errors"] = (
        std_shape_errors(res, kinds) if pseudorandom in res.transients else None)
    d = s.get("preferred_delay")
    figs["preferred delay, population mean (ms)"] = 1000 * d["mean_s"] if d else None
    figs["SD of participant means of F_h (N)"] = _sd(by_p)
    return figs


def check(figs: dict[str, float | None], widen: float = 1.0) -> dict[str, bool]:
    """Band name -> hit, for every band whose figure the study has (absent: not judged)."""
    return {b.name: b.contains(figs[b.name], widen) for b in BANDS if b.name in figs
            and figs[b.name] is not None}


def effects(res: report.Results, specs: list[str], alpha: float = ALPHA) -> dict[str, bool]:
    """Effect -> found. F_h pairs: the analysis's t-test at ``alpha`` (the thesis used no
    correction there); questions: the pairwise t-tests with Bonferroni correction (6.1.2);
    ``Qn:none``: true when no pair of that question is significant."""
    out: dict[str, bool] = {}
    tests = (res.summary.get("questionnaire") or {}).get("tests", [])
    comps = res.summary.get("force_comparison", [])
    for spec in specs:
        measure, a, b = parse_effect(spec)
        if measure == "F_h":
            c = next((c for c in comps if {c["a"], c["b"]} == {a, b}), None)
            p = c.get("p") if c else None
            out[spec] = p is not None and p < alpha
        elif a == "none":
            ps = [t["p_bonferroni"] for t in tests if t["question"] == measure]
            out[spec] = bool(ps) and not any(p is not None and p < alpha for p in ps)
        else:
            t = next((t for t in tests if t["question"] == measure and {t["a"], t["b"]} == {a, b}),
                     None)
            p = t.get("p_bonferroni") if t else None
            out[spec] = p is not None and p < alpha
    return out
