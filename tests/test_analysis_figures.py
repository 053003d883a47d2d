"""Figures fit for a paper: Likert axes on the scale's range, no bars from 0, brackets that
collide with nothing, single-participant CIs marked, integer steps not joined by a line."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from orchestrator.analysis import ordinal, plots, stats, transient  # noqa: E402
from orchestrator.analysis.readers import Response  # noqa: E402


def _responses(people: int, centre: dict[str, float], scale: int = 7) -> list[Response]:
    rng = np.random.default_rng(3)
    out = []
    for p in range(people):
        for c, m in centre.items():
            answers = {q: float(np.clip(round(m + rng.normal(0, 0.4)), 1, scale))
                       for q in ("Q1", "Q2")}
            out.append(Response(f"P{p + 1}", 1, c, answers))
    return out


def _result(people: int, centre: dict[str, float], scale: int = 7) -> dict:
    q = stats.questionnaire(_responses(people, centre, scale))
    q["ordinal"] = ordinal.questionnaire_ordinal(q["means"])
    q["scale"] = scale
    return q


def _boxes(fig, artists):
    renderer = fig.canvas.get_renderer()
    return [a.get_window_extent(renderer) for a in artists]


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


@pytest.mark.parametrize("scale", [7, 5])
def test_likert_axes_show_the_scale_and_no_bar_starts_at_zero(scale):
    res = _result(10, {"C1": 1.5, "C2": scale / 2 + 0.5, "C3": scale - 0.5}, scale)
    fig = plots.questionnaire_figure(res)
    fig.canvas.draw()
    for ax in fig.axes:
        assert not [p for p in ax.patches if isinstance(p, Rectangle)]  # no bars
        lo, hi = ax.get_ylim()
        assert lo == pytest.approx(0.5)
        assert [t for t in ax.get_yticks() if lo <= t <= hi] == list(range(1, scale + 1))
    assert fig.axes[0].get_ylabel().startswith(f"answer (1-{scale})")


def test_significance_brackets_collide_with_neither_titles_nor_each_other():
    res = _result(12, {"C1": 1.2, "C2": 3.0, "C3": 5.0, "C4": 6.8})
    sig = [t for t in res["tests"] if stats.stars(t["p_bonferroni"])]
    assert len([t for t in sig if t["question"] == "Q1"]) >= 4  # brackets must stack
    fig = plots.questionnaire_figure(res)
    fig.canvas.draw()
    suptitle = _boxes(fig, [fig._suptitle])[0]
    whole = fig.bbox
    assert whole.x0 <= suptitle.x0 and suptitle.x1 <= whole.x1  # not cut off
    for ax in fig.axes:
        marks = [t for t in ax.texts if set(t.get_text()) == {"*"}]
        brackets = [ln for ln in ax.lines if len(ln.get_xdata()) == 4]
        assert marks and len(marks) == len(brackets)
        boxes = _boxes(fig, marks) + _boxes(fig, brackets)
        title = _boxes(fig, [ax.title])[0]
        frame = ax.get_window_extent()
        for i, a in enumerate(_boxes(fig, marks)):
            assert not _overlap(a, title) and not _overlap(a, suptitle)
            assert frame.y0 <= a.y0 and a.y1 <= frame.y1 + 0.5  # inside the axes
            for b in boxes[i + 1:len(marks)]:
                assert not _overlap(a, b)
        for a in _boxes(fig, brackets):
            assert a.y1 <= frame.y1 + 0.5


def test_bracket_levels_never_put_overlapping_spans_on_one_level():
    spans = [(0, 1), (1, 2), (0, 2), (2, 3), (0, 3), (1, 3)]
    levels = plots.bracket_levels(spans)
    for i, (a, b) in enumerate(spans):
        for j, (c, d) in enumerate(spans[:i]):
            if levels[i] == levels[j]:
                assert b < c or a > d, (spans[i], spans[j])
    assert plots.bracket_levels([(0, 1), (2, 3)]) == [0, 0]


def test_a_single_participant_gets_ci_marked_not_estimable_not_zero_width():
    res = _result(1, {"C1": 2.0, "C2": 5.0})
    fig = plots.questionnaire_figure(res)
    fig.canvas.draw()
    for ax in fig.axes:
        notes = [t for t in ax.texts if "not" in t.get_text() and "estimable" in t.get_text()]
        assert len(notes) == 2
        assert not [c for c in ax.collections if isinstance(c, LineCollection)]  # no bars


def _holds_result() -> transient.StepMeans:
    rows = [{"participant": p, "step": s, "level": 4000.0 + 500 * s, "q0": 3000.0,
             "mean_force_n": 5.0 + s + k, "n_trials": 1}
            for k, p in enumerate(["1", "2", "10"]) for s in range(7)]
    average = [{"step": s, "level": 4000.0 + 500 * s, "mean_force_n": 6.0 + s,
                "sd_force_n": 1.0, "n_participants": 3} for s in range(7)]
    return transient.StepMeans("pseudorandom", rows, average)


def test_step_average_has_integer_steps_and_no_line_joining_them():
    fig = plots.step_average_figure(_holds_result())
    fig.canvas.draw()
    ax = fig.axes[0]
    ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks)
    for axis in fig.axes:
        for line in axis.lines:
            if isinstance(line, Line2D) and len(line.get_xdata()) > 1:
                assert line.get_linestyle() == "None", line.get_label()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[:3] == ["participant 1", "participant 2", "participant 10"]


def test_handshake_figure_legend_hides_no_error_bar_and_durations_are_on_a_log_axis():
    from orchestrator.analysis.dataset import Trial
    from orchestrator.analysis.handshakes import segment

    rng = np.random.default_rng(0)
    items = []
    for p in ("1", "2", "3"):
        for c in ("C1", "C2"):
            contact = np.concatenate([np.ones(300), np.zeros(1), np.ones(2), np.zeros(1)]) > 0
            F = np.where(contact, rng.uniform(10, 30, len(contact)), 0.0)
            items.append(segment(Trial(None, "legacy-ros", p, "user_study", c, 1, F, contact,
                                       1000.0)))
    fig = plots.handshake_figure(items)
    fig.canvas.draw()
    force, durations = fig.axes
    assert durations.get_xscale() == "log"
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is None:
            continue
        box = legend.get_window_extent()
        for line in ax.lines:
            for a in _boxes(fig, [line]):
                assert not _overlap(box, a)
    assert "mean of the participants' means" in force.get_title()


def test_a_single_participant_bar_is_marked_not_estimable():
    from orchestrator.analysis.dataset import Trial
    from orchestrator.analysis.handshakes import segment

    contact = np.ones(500) > 0
    items = [segment(Trial(None, "legacy-ros", "1", "user_study", "C1", 1,
                           np.full(500, 20.0), contact, 1000.0))]
    fig = plots.handshake_figure(items)
    fig.canvas.draw()
    assert any("estimable" in t.get_text() for t in fig.axes[0].texts)


def test_n_is_shown_under_each_controller_when_it_varies():
    responses = [r for r in _responses(4, {"C1": 2.0, "C2": 5.0})
                 if not (r.participant == "P4" and r.controller == "C2")]
    q = stats.questionnaire(responses)
    q["scale"] = 7
    fig = plots.questionnaire_figure(q)
    fig.canvas.draw()
    labels = [t.get_text() for t in fig.axes[0].get_xticklabels()]
    assert labels == ["C1\nn = 4", "C2\nn = 3"]


def test_the_duration_histogram_draws_every_stretch_and_marks_the_minimum():
    from matplotlib.patches import Rectangle

    from orchestrator.analysis import rules
    from orchestrator.analysis.dataset import Trial
    from orchestrator.analysis.handshakes import segment

    # per trial: a 0.5 s handshake, a 5 ms and a 50 ms fragment, and a 0.3 s grip that runs
    # to the file's end (not counted under --count separators)
    parts = [np.ones(500), np.zeros(1), np.ones(5), np.zeros(1), np.ones(50), np.zeros(1),
             np.ones(300)]
    contact = np.concatenate(parts) > 0
    items = [rules.apply(segment(Trial(None, "legacy-ros", p, "user_study", "C1", 1,
                                       np.where(contact, 20.0, 0.0), contact, 1000.0)),
                         rules.recipe("default", merge_gap_s=0.0, count="separators"))
             for p in ("1", "2")]
    fig = plots.handshake_figure(items, min_handshake_s=0.2)
    fig.canvas.draw()
    durations = fig.axes[1]
    bars = [p for p in durations.patches if isinstance(p, Rectangle)]
    assert sum(b.get_height() for b in bars) == 8  # all 4 stretches of both trials
    (minimum,) = [ln for ln in durations.lines if ln.get_label().startswith("minimum")]
    assert list(minimum.get_xdata()) == [0.2, 0.2]
    labels = [t.get_text() for t in durations.get_legend().get_texts()]
    assert labels == ["counted handshakes (2)", "dropped: shorter than the minimum (4)",
                      "not counted: ran to the file's end (2)", "minimum handshake 0.2 s"]
    assert "every stretch of contact (8)" in durations.get_title()
    assert "2 counted as handshakes" in durations.get_title()
