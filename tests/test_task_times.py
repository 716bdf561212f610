"""Eq. 18 has one home, ``AssemblyProblem.times``: the MDP, the DP and CP-SAT derive their fast
forms from it, so a setup attribute added there reaches all of them."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import hrc_asp
from hrc_asp.mdp.assembly import AssemblyMDP
from hrc_asp.problem.times import SetupAttribute, TaskTimes
from hrc_asp.solver.dp import solve


def sequences(problem):
    """Every feasible sequence of action indices (small problems only)."""
    for order in itertools.permutations(range(problem.n_tasks)):
        if problem.is_feasible(order):
            yield order


def sequence_time(times: TaskTimes, order) -> float:
    """A sequence's time by the rule itself: the held setup is the last task's."""
    done, held, total = 0, times.setups[0], 0.0
    for a in order:
        total += times.time(a, done, held)
        done |= 1 << a
        held = times.setups[times.setup_of[a]]
    return total


def test_the_problem_task_time_is_the_rule(airplane):
    rng = np.random.default_rng(0)
    times = airplane.times
    assert times.setup_of == tuple(sorted(set(airplane.tools)).index(t) + 1
                                   for t in airplane.tools)
    for _ in range(200):
        a, done = int(rng.integers(8)), int(rng.integers(256))
        tool = int(rng.integers(airplane.n_tools + 1))
        assert airplane.task_time(a, done, tool) == times.time(a, done, (tool,))
        expected = airplane.base_times[a] + sum(
            airplane.correction_matrix[k, a] for k in range(8) if done >> k & 1)
        if tool not in (0, airplane.tools[a]):
            expected += airplane.tool_change_time
        assert airplane.task_time(a, done, tool) == pytest.approx(expected)
    # The setup-time matrix: a change between tools, none from "nothing held".
    for s, held in enumerate(times.setups):
        for a in range(8):
            changes = held[0] not in (0, airplane.tools[a])
            assert times.setup_times[s, a] == (airplane.tool_change_time if changes else 0.0)


def with_direction(problem, change_time: float = 2.5):
    """The problem with a second setup attribute (a direction per task) costing time to change:
    only ``problem.times`` is told of it."""
    direction = SetupAttribute("direction", tuple(1 + i % 2 for i in range(problem.n_tasks)),
                               change_time)
    times = problem.times
    problem.__dict__["times"] = TaskTimes(times.base, times.corrections,
                                          (*times.attributes, direction))
    return problem


def test_a_new_setup_attribute_reaches_the_mdp_the_dp_and_cp_sat():
    problem = with_direction(hrc_asp.generate(6, seed=4, n_tools=2))
    times = problem.times
    assert len(times.setups) > len(set(problem.tools)) + 1  # (tool, direction) pairs
    exact = {order: sequence_time(times, order) for order in sequences(problem)}
    # The MDP, along every feasible sequence.
    mdp = AssemblyMDP(problem)
    for order, value in exact.items():
        mdp.reset()
        for a in order:
            mdp.step(a)
        assert mdp.deterministic_time == pytest.approx(value)
    # The DP's statistics over all sequences, and its optimum.
    solution = solve(problem)
    wanted = [v for order, v in exact.items()
              if not problem.is_unwanted(problem.ids_of(order))]
    assert solution.sequences == len(exact)
    assert solution.min_time == pytest.approx(min(exact.values()))
    assert solution.max_time == pytest.approx(max(exact.values()))
    assert solution.mean_time == pytest.approx(math.fsum(exact.values()) / len(exact))
    assert solution.best_wanted_time == pytest.approx(min(wanted))
    # CP-SAT's best wanted sequence, and its time by the rule.
    pytest.importorskip("ortools")
    from hrc_asp.solver.cpsat import solve_cpsat

    reference = solve_cpsat(problem, num_workers=1, time_limit=20.0)
    assert reference.status == "optimal"
    assert reference.time == pytest.approx(min(wanted))
    order = tuple(problem.index_of[t] for t in reference.sequence)
    assert exact[order] == pytest.approx(reference.time)
    # Without the direction's cost, the answers are the problem's own again.
    plain = with_direction(hrc_asp.generate(6, seed=4, n_tools=2), 0.0)
    assert solve(plain) == solve(hrc_asp.generate(6, seed=4, n_tools=2))
