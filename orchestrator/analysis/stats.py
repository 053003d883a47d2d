"""The statistics of chapter 6: F_h between controllers, the questionnaire, the preferred
delay. Tests come from scipy.stats; this module only picks them and lays out the results."""

from __future__ import annotations

import itertools
from collections.abc import Iterable

import numpy as np
from scipy import stats

from orchestrator.analysis.dataset import Session
from orchestrator.analysis.handshakes import TrialHandshakes
from orchestrator.analysis.legacy import MAPPING_HINT
from orchestrator.analysis.readers import Response
from orchestrator.analysis.rules import Rules, summarise


def participant_force(items: Iterable[TrialHandshakes], rules_: Rules | None = None
                      ) -> dict[str, dict[str, float]]:
    """controller -> participant -> mean F_h: over all in-contact samples, or weighted within
    the participant as ``rules_`` weight the by-controller table (per-trial means under
    ``--weight trials``, per-handshake means under ``--weight handshakes``)."""
    groups: dict[tuple[str, str], list[TrialHandshakes]] = {}
    for h in items:
        groups.setdefault((h.trial.controller, h.trial.participant), []).append(h)
    out: dict[str, dict[str, float]] = {}
    for (c, p), hs in sorted(groups.items()):
        if rules_ is None or rules_.weight == "participants":
            mean = summarise(hs, Rules(weight="samples"))["mean_force_n"]
        else:
            mean = summarise(hs, rules_)["mean_force_n"]
        if np.isfinite(mean):
            out.setdefault(c, {})[p] = mean
    return out


def compare_force(items: list[TrialHandshakes], a: str, b: str,
                  rules_: Rules | None = None) -> dict:
    """F_h under controller ``a`` vs ``b`` (thesis 6.1.1 uses a t-test).

    Paired t-test on per-participant means (weighted within the participant as ``rules_``
    say, sample-weighted without them) when every participant has both controllers
    (the within-subject design); otherwise Welch's t-test (unequal variances) on
    per-participant means, or on per-handshake means when a side has fewer than two
    participants. Effect size: Cohen's d_z (paired) or d with the mean of the two variances.
    """
    by = participant_force(items, rules_)
    pa, pb = by.get(a, {}), by.get(b, {})
    empty = [np.empty(0)]
    hs_a = np.concatenate([h.mean_force_n for h in items if h.trial.controller == a] or empty)
    hs_b = np.concatenate([h.mean_force_n for h in items if h.trial.controller == b] or empty)
    out: dict = {"a": a, "b": b}
    everyone = set(pa) | set(pb)
    if len(everyone) >= 2 and set(pa) == set(pb):
        keys = sorted(everyone)
        xa, xb = np.array([pa[k] for k in keys]), np.array([pb[k] for k in keys])
        res = stats.ttest_rel(xa, xb)
        diff = xa - xb
        d = float(diff.mean() / diff.std(ddof=1)) if diff.std(ddof=1) > 0 else float("nan")
        out.update(test="paired t-test (scipy.stats.ttest_rel)", unit="participant mean",
                   why="every participant has both controllers", effect="Cohen's d_z")
    else:
        if len(pa) >= 2 and len(pb) >= 2:
            xa, xb, unit = np.array(list(pa.values())), np.array(list(pb.values())), \
                "participant mean"
        else:
            xa, xb, unit = hs_a, hs_b, "handshake mean"
        if len(xa) < 2 or len(xb) < 2:
            return {**out, "test": "none", "why": "fewer than two values on a side",
                    "n_a": len(xa), "n_b": len(xb)}
        res = stats.ttest_ind(xa, xb, equal_var=False)
        pooled = np.sqrt((xa.var(ddof=1) + xb.var(ddof=1)) / 2.0)
        d = float((xa.mean() - xb.mean()) / pooled) if pooled > 0 else float("nan")
        out.update(test="Welch's t-test (scipy.stats.ttest_ind, equal_var=False)", unit=unit,
                   why="not every participant has both controllers", effect="Cohen's d")
    out.update(
        n_a=len(xa), n_b=len(xb), mean_a=float(xa.mean()), sd_a=float(xa.std(ddof=1)),
        mean_b=float(xb.mean()), sd_b=float(xb.std(ddof=1)), t=float(res.statistic),
        df=float(res.df), p=float(res.pvalue), effect_size=d,
        handshake_mean_a=float(hs_a.mean()) if len(hs_a) else float("nan"),
        handshake_sd_a=float(hs_a.std(ddof=1)) if len(hs_a) > 1 else float("nan"),
        handshake_mean_b=float(hs_b.mean()) if len(hs_b) else float("nan"),
        handshake_sd_b=float(hs_b.std(ddof=1)) if len(hs_b) > 1 else float("nan"),
    )
    return out


def questionnaire_means(responses: list[Response]) -> dict[str, dict[str, dict[str, float]]]:
    """question -> controller -> participant -> mean answer (over the repetitions)."""
    cells: dict[tuple[str, str, str], list[float]] = {}
    for r in responses:
        for q, v in r.answers.items():
            cells.setdefault((q, r.controller, r.participant), []).append(v)
    out: dict[str, dict[str, dict[str, float]]] = {}
    for (q, c, p), vals in sorted(cells.items()):
        out.setdefault(q, {}).setdefault(c, {})[p] = float(np.mean(vals))
    return out


NO_CONTROLLER = "without a controller"


def questionnaire_phases(responses: list[Response]) -> dict[str, list[Response]]:
    """The answers by questionnaire phase, in the order the phases first appear: each phase is
    analysed on its own (its own questions, scale and controllers). Answers given without a
    controller, in a file that does not say their phase, are a group of their own: they are
    never compared with a controller's as though "" were one."""
    out: dict[str, list[Response]] = {}
    for r in responses:
        out.setdefault(r.phase, []).append(r)
    for phase in list(out):
        mixed = out[phase]
        if any(r.controller for r in mixed) and not all(r.controller for r in mixed):
            out[phase] = [r for r in mixed if r.controller]
            out[f"{phase} {NO_CONTROLLER}".strip()] = [r for r in mixed if not r.controller]
    return out


def questionnaire(responses: list[Response]) -> dict:
    """M and SD per controller and question; paired t-tests over all controller pairs with
    Bonferroni correction (p times the number of pairs, capped at 1)."""
    means = questionnaire_means(responses)
    descriptive, tests = [], []
    for q, by_c in means.items():
        controllers = sorted(by_c)
        for c in controllers:
            vals = np.array(list(by_c[c].values()))
            n = len(vals)
            sd = float(vals.std(ddof=1)) if n > 1 else float("nan")
            half = float(stats.t.ppf(0.975, n - 1) * sd / np.sqrt(n)) if n > 1 else float("nan")
            descriptive.append({"question": q, "controller": c, "n": n, "M": float(vals.mean()),
                                "SD": sd, "ci95_half_width": half})
        pairs = list(itertools.combinations(controllers, 2))
        for a, b in pairs:
            common = sorted(set(by_c[a]) & set(by_c[b]))
            row = {"question": q, "a": a, "b": b, "n": len(common), "m_pairs": len(pairs)}
            if len(common) < 2:
                tests.append({**row, "t": float("nan"), "df": float("nan"),
                              "p": float("nan"), "p_bonferroni": float("nan"),
                              "note": f"{len(common)} participant(s) answered under both; a "
                              "paired t-test needs 2 or more"})
                continue
            xa = np.array([by_c[a][k] for k in common])
            xb = np.array([by_c[b][k] for k in common])
            diff = np.round(xa - xb, 9)
            if np.ptp(diff) == 0.0:
                # every participant's difference is the same: sd = 0 and the t-test is
                # undefined (scipy would report a t near 1e15 from rounding noise)
                t = float(np.sign(diff[0]) * np.inf) if diff[0] else float("nan")
                tests.append({**row, "t": t, "df": float(len(common) - 1), "p": float("nan"),
                              "p_bonferroni": float("nan"),
                              "note": "all paired differences equal: t-test undefined"})
                continue
            res = stats.ttest_rel(xa, xb)
            p = float(res.pvalue)
            tests.append({**row, "t": float(res.statistic), "df": float(res.df), "p": p,
                          "p_bonferroni": min(1.0, p * len(pairs)) if np.isfinite(p) else p})
    return {"means": means, "descriptive": descriptive, "tests": tests}


def stars(p: float) -> str:
    """``***`` p < .001, ``**`` p < .01, ``*`` p < .05, else empty."""
    if not np.isfinite(p):
        return ""
    return "***" if p < 0.001 else "**" if p < 0.01 else "*" if p < 0.05 else ""


def preferred_delays(sessions: list[Session]) -> dict:
    """Per participant the preferred delay: the last journal ``delay_chosen`` event's
    ``delay_s``, else the manifest's ``preferred_delay_s``; and the mean over participants."""
    per: dict[str, dict] = {}
    for s in sessions:
        chosen = [e for e in s.journal if e.get("event") == "delay_chosen" and "delay_s" in e]
        if chosen:
            per[s.participant] = {"delay_s": float(chosen[-1]["delay_s"]), "source": "journal",
                                  "session": str(s.path)}
        elif isinstance(s.manifest.get("preferred_delay_s"), int | float):
            per[s.participant] = {"delay_s": float(s.manifest["preferred_delay_s"]),
                                  "source": "manifest", "session": str(s.path)}
    values = np.array([v["delay_s"] for v in per.values()])
    return {"by_participant": per,
            "mean_s": float(values.mean()) if len(values) else float("nan"),
            "sd_s": float(values.std(ddof=1)) if len(values) > 1 else float("nan"),
            "n": len(values)}


def force_note(c: dict, legacy: bool = False) -> str:
    """What the data show for one comparison, in words (the thesis found C2 19 N vs C3 27.4 N);
    ``legacy``: original-rig folders, whose mapping to controllers may be the cause."""
    if c.get("test") == "none" or "mean_a" not in c:
        return f"not tested: {c.get('why', 'no data')}"
    a, b = c["mean_a"], c["mean_b"]
    rel = abs(a - b) / max(abs(a), abs(b)) if max(abs(a), abs(b)) > 0 else 0.0
    text = (f"in this data set {c['a']} and {c['b']} have mean F_h {a:.3g} N and {b:.3g} N "
            f"({c['unit']}s), a difference of {abs(a - b):.3g} N ({100 * rel:.1f} %)")
    if rel < 0.05 and legacy:
        text += f"; {MAPPING_HINT}"
    elif rel < 0.05:
        text += "; almost the same"
    return text
