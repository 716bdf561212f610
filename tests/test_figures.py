"""The sequence-time histogram stays small whatever the problem's time range."""

import numpy as np

import hrc_asp
from hrc_asp.experiments.paper.figures import distribution_figure, sequence_time_bins
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.parts import Task
from hrc_asp.solver import dp as solver


def test_histogram_bins_are_bounded_and_unchanged_for_ordinary_ranges():
    airplane = np.array([t for _, t, _ in solver.enumerate_sequences(
        hrc_asp.load_problem("airplane"))])
    np.testing.assert_array_equal(sequence_time_bins(airplane),
                                  np.arange(66.75, 77.25 + 0.1, 0.5))
    wide = np.array([0.5, 1e9 + 0.5])
    edges = sequence_time_bins(wide, max_bins=200)
    assert 2 <= edges.size <= 201
    counts, _ = np.histogram(wide, bins=edges)
    assert counts.sum() == 2 and counts[0] == 1 and counts[-1] == 1
    width = edges[1] - edges[0]
    assert width % 0.5 == 0  # still whole multiples of the ordinary 0.5 t.u.
    assert sequence_time_bins(np.array([3.0])).size >= 2


def test_distribution_figure_of_a_wide_time_range_allocates_little(tmp_path, peak_memory):
    problem = AssemblyProblem("wide", (Task(1, "a", 0.5, 1), Task(2, "b", 1e9, 1)), 0.0)
    with peak_memory() as peak:
        path = distribution_figure(tmp_path / "distribution.png", problem)
    assert path is not None and path.stat().st_size > 1000
    assert peak.bytes < 200 * 2**20  # the unbounded 0.5 t.u. bins needed 7.45 GiB here


# ------------------------------------------------------------------ study figures


def _log(times, unwanted=(), algorithm="model-based", setting="deterministic", seed=0):
    from hrc_asp.experiments.paper.metrics import TrialLog

    times = np.asarray(times, dtype=np.float64)
    flags = np.zeros(times.size, dtype=bool)
    flags[list(unwanted)] = True
    return TrialLog(algorithm, setting, seed, times, times, flags, np.ones(times.size, bool),
                    np.zeros(times.size, dtype=int))


def _shown_ticks(ax) -> list[str]:
    """The y tick labels inside the axis' view, as drawn."""
    ax.figure.canvas.draw()
    low, high = ax.get_ylim()
    return [label.get_text() for tick, label in zip(ax.get_yticks(), ax.get_yticklabels(),
                                                    strict=True) if low <= tick <= high]


def test_a_few_unwanted_get_whole_ticks_and_thousands_a_log_axis():
    import matplotlib.pyplot as plt

    from hrc_asp.experiments.paper.figures import budget_plot, unwanted_plot

    few = [_log([67.0] * 300, unwanted=range(0, 16, 2), seed=s) for s in (0, 1)]  # 8 each
    fig = budget_plot(few, 67.0)
    ticks = _shown_ticks(fig.axes[1])  # the cumulative unwanted panel
    plt.close(fig)
    assert len(ticks) >= 3 and ticks[0] == "0" and all(t.isdigit() for t in ticks), ticks
    fig = unwanted_plot(few, "deterministic")
    assert fig.axes[0].get_yscale() == "linear" and len(_shown_ticks(fig.axes[0])) >= 3
    plt.close(fig)
    many = [_log([70.0] * 3000, unwanted=range(3000), algorithm="random")]
    fig = budget_plot(many, 67.0)
    ticks = _shown_ticks(fig.axes[1])
    plt.close(fig)
    assert fig.axes[1].get_yscale() == "symlog"
    assert {"0", "10", "100", "1 000", "2 000"} <= set(ticks), ticks


def test_the_time_curve_starts_at_a_full_window_and_the_title_says_each_thing_once():
    import matplotlib.pyplot as plt

    from hrc_asp.experiments.paper.figures import time_plot

    logs = [_log(np.linspace(75.0, 67.0, 300), algorithm=a, setting=s, seed=k)
            for a in ("a2c", "qlearning") for s in ("deterministic", "stochastic")
            for k in (0, 1)]
    fig = time_plot(logs, "deterministic", 67.0)
    ax = fig.axes[0]
    curves = [line for line in ax.get_lines() if line.get_label() in ("a2c", "qlearning")]
    assert len(curves) == 2 and all(line.get_xdata()[0] == 100 for line in curves)
    assert "100-episode mean" in ax.get_ylabel()
    assert ax.get_title() == "Assembly time (deterministic; mean ± std over seeds)"
    plt.close(fig)
    fig = time_plot(logs, "stochastic", 67.0)
    assert fig.axes[0].get_title() == ("Assembly time (stochastic, deterministic-equivalent; "
                                       "mean ± std over seeds)")
    plt.close(fig)
    short = [_log([70.0] * 40, seed=k) for k in (0, 1)]  # shorter than the window
    fig = time_plot(short, "deterministic", 67.0)
    (curve,) = [line for line in fig.axes[0].get_lines() if line.get_label() == "model-based"]
    assert curve.get_xdata()[0] == 40 and "40-episode mean" in fig.axes[0].get_ylabel()
    plt.close(fig)
