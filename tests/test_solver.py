"""The exact solver: airplane statistics, brute force agreement, optimality properties."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import brute_force, sequence_time

import hrc_asp
from hrc_asp import AdjacentRule, BeforeRule, PositionRule
from hrc_asp.problem.analysis import has_wanted_sequence
from hrc_asp.solver.dp import enumerate_sequences


def test_airplane_statistics(airplane):
    s = hrc_asp.solve(airplane)
    assert s.sequences == 3360  # as the paper's text says
    # From the paper's tables (the text's 64.0 / 82.0 / 73.2 cannot come from them).
    assert (s.min_time, s.max_time) == (67.0, 76.5)
    assert s.mean_time == pytest.approx(72.2142857, abs=1e-6)
    assert s.optimal_time == 67.0 and s.optimal_count == 12
    assert len(s.optimal_sequences) == 12
    assert s.best_wanted_time == 67.0
    assert s.best_wanted_sequence is not None
    assert not airplane.is_unwanted(s.best_wanted_sequence)
    assert s.unwanted_fraction == pytest.approx(780 / 3360)


def test_airplane_agrees_with_brute_force_and_enumeration(airplane):
    s = hrc_asp.solve(airplane)
    ref = brute_force(airplane)
    assert s.sequences == ref["count"]
    assert s.mean_time == pytest.approx(ref["mean"])
    assert [list(x) for x in s.optimal_sequences] == [list(x) for x in ref["optimal"]]
    assert s.wanted_sequences == ref["wanted"]
    listed = list(enumerate_sequences(airplane))
    assert len(listed) == 3360
    assert {ids: t for ids, t, _ in listed} == pytest.approx(ref["times"])
    assert sum(unwanted for *_, unwanted in listed) == 3360 - ref["wanted"]


def test_optimal_sequence_listing_is_capped_but_count_is_exact(airplane):
    s = hrc_asp.solve(airplane, max_sequences=3)
    assert len(s.optimal_sequences) == 3 and s.optimal_count == 12


def problems(max_tasks: int = 6):
    return st.builds(
        lambda n, seed, p, d, k: hrc_asp.generate(n, seed, edge_probability=p,
                                                  correction_density=d, n_preferences=k),
        st.integers(1, max_tasks), st.integers(0, 10_000), st.sampled_from([0.0, 0.2, 0.5]),
        st.sampled_from([0.0, 0.3, 0.8]), st.integers(0, 3),
    )


@settings(max_examples=60, deadline=None)
@given(problems(), st.booleans())
def test_solver_equals_brute_force_on_small_random_problems(problem, first_pickup):
    problem = problem.replace(first_pickup_is_change=first_pickup)
    s = hrc_asp.solve(problem)
    ref = brute_force(problem)
    assert s.sequences == ref["count"]
    assert s.min_time == pytest.approx(ref["min"])
    assert s.max_time == pytest.approx(ref["max"])
    assert s.mean_time == pytest.approx(ref["mean"])
    assert s.optimal_count == len(ref["optimal"])
    listed = sorted(s.optimal_sequences)
    assert len(listed) == min(100, len(ref["optimal"]))
    assert set(listed) <= set(ref["optimal"])  # all of them when there are at most 100
    assert s.wanted_sequences == ref["wanted"]
    if ref["best_wanted"] is None:
        assert s.best_wanted_time is None and s.best_wanted_sequence is None
    else:
        assert s.best_wanted_time == pytest.approx(ref["best_wanted"])


@settings(max_examples=25, deadline=None)
@given(problems(max_tasks=12), st.integers(0, 2**32 - 1))
def test_optimum_bounds_every_sampled_sequence_and_is_attained(problem, seed):
    s = hrc_asp.solve(problem)
    for seq in s.optimal_sequences:
        assert sequence_time(problem, seq) == pytest.approx(s.optimal_time)
    if s.best_wanted_sequence is not None:
        assert not problem.is_unwanted(s.best_wanted_sequence)
        assert sequence_time(problem, s.best_wanted_sequence) == pytest.approx(s.best_wanted_time)
    mdp = hrc_asp.AssemblyMDP(problem)
    rng = random.Random(seed)
    for _ in range(30):
        mdp.reset()
        while not mdp.finished:
            mdp.step(rng.choice(mdp.valid_actions()))
        assert s.optimal_time <= mdp.deterministic_time + 1e-9
        assert mdp.deterministic_time <= s.max_time + 1e-9
        if not mdp.unwanted and s.best_wanted_time is not None:
            assert s.best_wanted_time <= mdp.deterministic_time + 1e-9


def test_preference_kinds_in_the_wanted_optimum(airplane):
    # Rules that rule out the unconstrained optima: the best wanted time must get worse and
    # agree with brute force for each kind.
    for rule in (AdjacentRule(7, 1), BeforeRule(7, 8), PositionRule(7, 1)):
        problem = airplane.replace(preferences=(rule,))
        s = hrc_asp.solve(problem)
        ref = brute_force(problem)
        assert s.best_wanted_time == pytest.approx(ref["best_wanted"])
        assert s.wanted_sequences == ref["wanted"]
        assert not problem.is_unwanted(s.best_wanted_sequence)


def test_unsatisfiable_preferences_leave_no_wanted_sequence(airplane):
    # Task 7 may be first or not; forbidding both positions 1..8 leaves nothing.
    rules = tuple(PositionRule(7, p) for p in range(1, 9))
    problem = airplane.replace(preferences=rules)
    assert not has_wanted_sequence(problem)
    s = hrc_asp.solve(problem)
    assert s.wanted_sequences == 0 and s.unwanted_fraction == 1.0
    assert s.best_wanted_time is None and s.solve_dict() == {"time": None, "sequence": None}


def test_solver_handles_twenty_tasks():
    problem = hrc_asp.generate(20, seed=1)
    s = hrc_asp.solve(problem, max_sequences=5)
    assert s.sequences > 0 and s.min_time <= s.mean_time <= s.max_time
    assert sequence_time(problem, s.optimal_sequences[0]) == pytest.approx(s.optimal_time)


def test_problem_built_in_python_with_lists():
    problem = hrc_asp.AssemblyProblem(
        name="two", tool_change_time=1.0,
        tasks=[hrc_asp.Task(1, "a", 1.0, 1, []), hrc_asp.Task(2, "b", 2.0, 2, [1])])
    assert problem.tasks[1].after == (1,)
    s = hrc_asp.solve(problem)
    # 1 then 2: 1.0 + (2.0 + change of tool 1 -> 2: 1.0) = 4.0, the only sequence.
    assert (s.sequences, s.optimal_time, s.optimal_sequences) == (1, 4.0, ((1, 2),))
    with pytest.raises(hrc_asp.ProblemError, match=r"<memory>: tasks\[1\] \(id 2\).after"):
        problem.replace(tasks=(problem.tasks[0], hrc_asp.Task(2, "b", 2.0, 2, (3,))))
