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
