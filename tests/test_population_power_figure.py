"""``power.png`` reads as it should: whole participant numbers on the axis, lines that stay
visible where powers coincide (each its own marker, a small sideways offset), and
``Q4: no significant pair``, which is not a power, in a panel of its own."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

from orchestrator.simulation.power import figure, tabulate  # noqa: E402

SIZES = [6, 10, 15]
EFFECTS = ["Q2:C2-C4", "Q3:C2-C4", "Q5:C2-C3", "F_h:C2-C3", "Q4:none"]


def _rows() -> list[dict]:
    """Ten studies per size in which Q2, Q3 and Q5 are found equally often (as in a run of
    10 studies at N = 6, 10, 15)."""
    found = {6: 6, 10: 10, 15: 10}
    results = [{"n": n, "found": {"Q2:C2-C4": k < found[n], "Q3:C2-C4": k < found[n],
                                  "Q5:C2-C3": k < found[n], "F_h:C2-C3": True,
                                  "Q4:none": k < 9}}
               for n in SIZES for k in range(10)]
    return tabulate(results, SIZES, EFFECTS)


def _series(ax) -> dict[str, tuple[list[float], list[float], str]]:
    """label -> (x, y, marker) of each errorbar line."""
    out = {}
    for c in ax.containers:
        line = c.lines[0]
        out[c.get_label()] = (list(line.get_xdata()), list(line.get_ydata()),
                              line.get_marker())
    return out


def test_the_participant_axis_has_whole_numbers_the_simulated_sizes() -> None:
    fig = figure(_rows(), EFFECTS)
    for ax in fig.axes:
        assert list(ax.get_xticks()) == SIZES
    labels = [t.get_text() for t in fig.axes[-1].get_xticklabels()]
    assert labels == ["6", "10", "15"]


def test_coinciding_powers_stay_visible() -> None:
    fig = figure(_rows(), EFFECTS)
    series = _series(fig.axes[0])
    same = [series[e] for e in ("Q2:C2-C4", "Q3:C2-C4", "Q5:C2-C3")]
    assert same[0][1] == same[1][1] == same[2][1]  # the powers coincide ...
    xs = [tuple(x) for x, _y, _m in same]
    assert len(set(xs)) == 3  # ... the points do not
    assert len({m for _x, _y, m in series.values()}) == len(series)  # one marker each
    for x, _y, _m in series.values():  # the offset stays well inside the gap between sizes
        assert all(abs(a - n) < 1.0 for a, n in zip(x, SIZES, strict=True))


def test_no_significant_pair_is_not_drawn_as_a_power() -> None:
    fig = figure(_rows(), EFFECTS)
    power, null = fig.axes
    assert "Q4: no significant pair" not in _series(power)
    assert list(_series(null)) == ["Q4: no significant pair"]
    assert "no pair" in null.get_ylabel() and "finding the effect" in power.get_ylabel()
    only_powers = figure(_rows(), EFFECTS[:-1])
    assert len(only_powers.axes) == 1
