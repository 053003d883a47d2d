"""Tests for ordinal (Likert) answers, beside the thesis's paired t-tests: the Friedman test
over the controllers, and Wilcoxon signed-rank pairs with Holm's correction. scipy.stats does
the tests and statsmodels the correction; this module only lays them out."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from scipy import stats
from statsmodels.stats.multitest import multipletests

from orchestrator.analysis.errors import natural_key

NAN = float("nan")


def _complete(by_c: dict[str, dict[str, float]]) -> tuple[list[str], list[str]]:
    """Controllers, and the participants who answered under every one of them."""
    controllers = sorted(by_c, key=natural_key)
    people = set.intersection(*(set(by_c[c]) for c in controllers)) if controllers else set()
    return controllers, sorted(people, key=natural_key)


def friedman(q: str, by_c: dict[str, dict[str, float]]) -> dict:
    """Friedman's chi-square over the controllers, on participants with every controller."""
    controllers, people = _complete(by_c)
    row: dict[str, Any] = {"question": q, "k": len(controllers), "n": len(people),
                           "chi2": NAN, "df": NAN, "p": NAN, "note": ""}
    if len(controllers) < 3 or len(people) < 2:
        row["note"] = "needs 3 or more controllers and 2 or more complete participants"
        return row
    samples = [np.array([by_c[c][p] for p in people]) for c in controllers]
    if all(np.ptp(np.column_stack(samples), axis=1) == 0):
        row["note"] = "every participant answered alike under every controller"
        return row
    res = stats.friedmanchisquare(*samples)
    row.update(chi2=float(res.statistic), df=float(len(controllers) - 1), p=float(res.pvalue))
    return row


def wilcoxon_pairs(q: str, by_c: dict[str, dict[str, float]]) -> list[dict[str, Any]]:
    """Wilcoxon signed-rank test for every pair of controllers, Holm-corrected within the
    question (the same family as the Bonferroni correction of the t-tests)."""
    controllers = sorted(by_c, key=natural_key)
    rows: list[dict[str, Any]] = []
    for a, b in itertools.combinations(controllers, 2):
        common = sorted(set(by_c[a]) & set(by_c[b]), key=natural_key)
        row: dict[str, Any] = {"question": q, "a": a, "b": b, "n": len(common), "W": NAN, "p": NAN,
               "p_holm": NAN, "note": ""}
        diff = np.array([by_c[a][k] - by_c[b][k] for k in common])
        if len(common) < 2:
            row["note"] = "fewer than 2 participants with both"
        elif not np.any(np.round(diff, 9)):
            row["note"] = "every paired difference is zero"
        else:
            res = stats.wilcoxon(diff)
            row.update(W=float(res.statistic), p=float(res.pvalue))
        rows.append(row)
    ps = [r["p"] for r in rows if np.isfinite(r["p"])]
    if ps:
        corrected = iter(multipletests(ps, method="holm")[1])
        for r in rows:
            if np.isfinite(r["p"]):
                r["p_holm"] = float(next(corrected))
    return rows


def questionnaire_ordinal(means: dict[str, dict[str, dict[str, float]]]) -> dict:
    """question -> Friedman row and Wilcoxon rows, from stats.questionnaire_means."""
    questions = sorted(means, key=natural_key)
    return {"friedman": [friedman(q, means[q]) for q in questions],
            "wilcoxon": [r for q in questions for r in wilcoxon_pairs(q, means[q])]}
