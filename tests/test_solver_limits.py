"""The exact solver at its limits: 60 tasks, large tool ids, huge layers, large times."""

from __future__ import annotations

import itertools
import math
from decimal import Decimal
from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import sequence_time

import hrc_asp
from hrc_asp.cli import main as cli_main
from hrc_asp.errors import SolverLimitError
from hrc_asp.problem.graph import maximum_antichain
from hrc_asp.problem.io import problem_to_toml
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.parts import AdjacentRule, Correction, PositionRule, Task
from hrc_asp.problem.validation import MAX_TOOL
from hrc_asp.solver import dp as solver
from hrc_asp.solver import limits


def chain(n: int, tools: tuple[int, int] = (1, 2), preferences: tuple = ()) -> AssemblyProblem:
    """Tasks 1..n, each after the previous one: exactly one feasible sequence."""
    tasks = tuple(Task(i, f"t{i}", 1.0 + i % 3, tools[i % 2], (i - 1,) if i > 1 else ())
                  for i in range(1, n + 1))
    return AssemblyProblem("chain", tasks, 1.5, preferences=preferences)


def assert_single_sequence(problem: AssemblyProblem) -> None:
    s = hrc_asp.solve(problem)
    only = tuple(range(1, problem.n_tasks + 1))
    expected = sequence_time(problem, only)
    assert (s.sequences, s.optimal_count, s.optimal_sequences) == (1, 1, (only,))
    assert s.optimal_time == pytest.approx(expected) and s.max_time == s.optimal_time
    assert s.wanted_sequences == 1
    assert s.best_wanted_sequence == only and s.best_wanted_time == s.optimal_time


def test_58_task_chain_with_an_adjacency_rule_has_its_one_sequence():
    # The rule (never broken here) makes the wanted DP remember the last task: 59 memory values.
    assert_single_sequence(chain(58, preferences=(AdjacentRule(5, 7),)))


@pytest.mark.parametrize("n", [53, 56, 60])
def test_chain_with_the_largest_tool_id_has_its_one_sequence(n):
    assert_single_sequence(chain(n, tools=(1, MAX_TOOL)))


def test_60_task_chain_with_large_tools_and_an_adjacency_rule():
    assert_single_sequence(chain(60, tools=(MAX_TOOL, 3), preferences=(AdjacentRule(1, 3),)))


def free_then_chain() -> AssemblyProblem:
    """55 tasks: 51..55 in any order first, then 1..50 in a chain; tools 1 and the largest."""
    tool = {i: MAX_TOOL if i % 2 else 1 for i in range(1, 56)}
    tasks = tuple(Task(i, f"t{i}", 1.0 + i % 3, tool[i],
                       ((i - 1,) if i > 1 else (51, 52, 53, 54, 55)) if i <= 50 else ())
                  for i in range(1, 56))
    corrections = (Correction(51, 53, -0.5), Correction(54, 52, 1.5))
    return AssemblyProblem("free then chain", tasks, 1.0, corrections=corrections)


def test_55_task_problem_has_the_right_state_count(monkeypatch):
    # Far fewer states than this limit; a wrong key encoding made up enough to be refused.
    monkeypatch.setattr(limits, "MAX_LAYER_STATES", 10_000)
    problem = free_then_chain()
    free = (51, 52, 53, 54, 55)
    tool = {t.id: t.tool for t in problem.tasks}
    # A state is (done set, tool held). The free tasks' subsets of size k, each with any tool
    # of its tasks held (the last done), then one state per chain step.
    expected = 1 + sum(len({tool[t] for t in subset})
                       for k in range(1, 6) for subset in itertools.combinations(free, k)) + 50
    layers = solver._DynamicProgram(problem, None).run()
    assert len(layers) == 56
    assert sum(layer.best.size for layer in layers) == expected

    s = hrc_asp.solve(problem)
    times = {order + tuple(range(1, 51)): sequence_time(problem, order + tuple(range(1, 51)))
             for order in itertools.permutations(free)}
    best = min(times.values())
    assert s.sequences == 120
    assert s.optimal_time == pytest.approx(best)
    assert set(s.optimal_sequences) == {seq for seq, t in times.items() if t == best}
    assert s.max_time == pytest.approx(max(times.values()))


def test_unconstrained_25_tasks_are_refused_at_once_with_little_memory(tmp_path, capsys,
                                                                      peak_memory):
    problem = hrc_asp.generate(25, 0, edge_probability=0.0)
    with peak_memory() as peak, pytest.raises(SolverLimitError) as caught:
        hrc_asp.solve(problem)
    assert peak.bytes < 20 * 2**20  # refused before any layer is built
    message = str(caught.value)
    assert "\n" not in message
    assert "25 tasks" in message and f"{limits.MAX_LAYER_STATES:,}" in message

    path = tmp_path / "free25.toml"
    path.write_text(problem_to_toml(problem), encoding="utf-8")
    # ``solve`` goes to CP-SAT by itself; asked for the DP, it refuses as ``stats`` does.
    for argv in (["stats", str(path)], ["solve", str(path), "--method", "dp"]):
        assert cli_main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "exact solver cannot handle" in err


def six_chains() -> AssemblyProblem:
    """24 tasks in six chains of four: only six can be done in any order, yet ~4 500 states."""
    tasks = tuple(Task(4 * c + j + 1, f"t{4 * c + j + 1}", 1.0 + j, (j + c) % 3 + 1,
                       (4 * c + j,) if j else ()) for c in range(6) for j in range(4))
    return AssemblyProblem("six chains", tasks, 1.0)


def test_a_layer_too_large_is_refused_before_its_states_are_allocated(monkeypatch):
    problem = six_chains()
    tool = {t.id: t.tool for t in problem.tasks}
    # A done-set takes a prefix of each chain; a state adds the tool held, that of one of the
    # prefixes' last tasks; each state may go on with the next task of any unfinished chain.
    # The candidates for layer k + 1 are the states of layer k times their next tasks.
    candidates = [0] * 25
    for prefix in itertools.product(range(5), repeat=6):
        tops = {tool[4 * c + length] for c, length in enumerate(prefix) if length}
        candidates[sum(prefix)] += max(1, len(tops)) * sum(1 for length in prefix if length < 4)
    limit = 2_000
    first = next(k for k, c in enumerate(candidates) if c > limit)
    monkeypatch.setattr(limits, "MAX_LAYER_STATES", limit)
    merge = solver._DynamicProgram.__dict__["_merge"]

    def checked_merge(self, parts):
        allocated = sum(part[0].size for part in parts)
        assert allocated <= limits.MAX_LAYER_STATES, f"{allocated} candidate states allocated"
        return merge.__func__(parts) if isinstance(merge, staticmethod) else merge(self, parts)

    monkeypatch.setattr(solver._DynamicProgram, "_merge", checked_merge)
    with pytest.raises(SolverLimitError) as caught:
        hrc_asp.solve(problem)
    message = str(caught.value)
    assert "\n" not in message and message.startswith(problem.source)
    assert (f"DP layer {first + 1} would be built from {candidates[first]:,} candidate states "
            f"(limit {limit:,})") in message


def test_sorting_on_two_columns_gives_the_same_solutions(monkeypatch, airplane):
    # Near 60 tasks the (done, memory) keys do not fit one int64 and the layers are sorted on
    # both columns; that path must agree with the packed one on problems of every kind.
    problems = [hrc_asp.generate(9, seed, n_preferences=3) for seed in range(6)]
    problems.append(airplane.replace(preferences=(AdjacentRule(7, 1), PositionRule(7, 1))))
    packed = [hrc_asp.solve(p) for p in problems]
    init = solver._DynamicProgram.__init__

    def unpacked_init(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self.packed = False

    monkeypatch.setattr(solver._DynamicProgram, "__init__", unpacked_init)
    assert [hrc_asp.solve(p) for p in problems] == packed


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 9), st.integers(0, 10_000), st.sampled_from([0.0, 0.2, 0.4, 0.7]))
def test_maximum_antichain_is_an_antichain_of_the_largest_size(n, seed, p):
    problem = hrc_asp.generate(n, seed, edge_probability=p, n_preferences=0)
    prereq = problem.prerequisite_masks

    def below(mask: int) -> int:  # the mask's tasks and everything they wait for
        while True:
            grown = mask
            for i in range(n):
                if mask >> i & 1:
                    grown |= prereq[i]
            if grown == mask:
                return mask
            mask = grown

    def is_antichain(tasks) -> bool:
        return all(not below(prereq[i]) >> j & 1 for i in tasks for j in tasks)

    largest = max(k for k in range(1, n + 1)
                  if any(is_antichain(c) for c in itertools.combinations(range(n), k)))
    found = maximum_antichain(problem.prerequisite_masks)
    assert is_antichain(found) and len(found) == largest


def test_times_near_a_billion_only_the_faster_sequence_is_optimal():
    # 1 then 2: 1e9 + (1e9 + 0.9); 2 then 1: 1e9 + 1e9. Only "2 1" is optimal.
    tasks = (Task(1, "a", 1e9, 1), Task(2, "b", 1e9, 2))
    problem = AssemblyProblem("big", tasks, 0.0, corrections=(Correction(1, 2, 0.9),))
    s = hrc_asp.solve(problem)
    assert (s.optimal_time, s.optimal_count, s.optimal_sequences) == (2e9, 1, ((2, 1),))
    assert s.max_time == 2e9 + 0.9 and s.best_wanted_sequence == (2, 1)

    # With a rule (never broken), the best wanted comes from the second DP.
    third = Task(3, "c", 5.0, 1, (1, 2))
    ruled = problem.replace(tasks=(*tasks, third), preferences=(PositionRule(3, 1),))
    s = hrc_asp.solve(ruled)
    assert (s.optimal_count, s.optimal_sequences) == (1, ((2, 1, 3),))
    assert s.best_wanted_sequence == (2, 1, 3) and s.best_wanted_time == 2e9 + 5.0


def test_decimal_times_that_sum_equal_are_equal():
    # Float sums of 0.1, 0.2 and 0.3 depend on the order; as decimals all six orders take 0.6.
    tasks = (Task(1, "a", 0.1, 1), Task(2, "b", 0.2, 1), Task(3, "c", 0.3, 1))
    s = hrc_asp.solve(AssemblyProblem("tenths", tasks, 1.0))
    assert (s.optimal_time, s.optimal_count, len(s.optimal_sequences)) == (0.6, 6, 6)
    assert (s.min_time, s.max_time) == (0.6, 0.6)


def test_times_with_many_digits_still_solve():
    # Too many significant digits for exact integers at this magnitude: the solver rounds at
    # a resolution finer than float64's and still finds the four optima, whose float sums
    # differ in the last digits (one change of tool each; the other two orders have two).
    tasks = (Task(1, "a", 1e9 / 3, 1), Task(2, "b", math.pi * 1e8, 2), Task(3, "c", 1 / 7, 1))
    problem = AssemblyProblem("digits", tasks, math.e)
    s = hrc_asp.solve(problem)
    assert s.optimal_count == 4
    assert s.optimal_sequences == ((1, 3, 2), (2, 1, 3), (2, 3, 1), (3, 1, 2))
    assert s.optimal_time == pytest.approx(1e9 / 3 + math.pi * 1e8 + 1 / 7 + math.e, rel=1e-15)
    assert s.max_time == pytest.approx(s.optimal_time + math.e, rel=1e-15)


def exact_time(problem: AssemblyProblem, ids: tuple[int, ...]) -> Fraction:
    """Eq. 17 in exact decimals (each time as the decimal its shortest repr shows)."""
    def dec(x: float) -> Fraction:
        return Fraction(Decimal(repr(float(x))))

    task = {t.id: t for t in problem.tasks}
    done: set[int] = set()
    tool, total = 0, Fraction(0)
    for tid in ids:
        total += dec(task[tid].base_time)
        total += sum((dec(c.delta) for c in problem.corrections
                      if c.task == tid and c.done in done), Fraction(0))
        if tool != task[tid].tool and (tool != 0 or problem.first_pickup_is_change):
            total += dec(problem.tool_change_time)
        done.add(tid)
        tool = task[tid].tool
    return total


@st.composite
def decimal_problems(draw):
    """Small problems with decimal times of very different sizes and sparse tool ids."""
    n = draw(st.integers(1, 6))
    times = st.sampled_from([0.1, 0.2, 0.3, 2.5, 7.25, 123456.789, 999999999.1, 1e9])
    tasks = tuple(
        Task(i, f"t{i}", draw(times), draw(st.sampled_from([1, 7, MAX_TOOL])),
             tuple(j for j in range(1, i) if draw(st.booleans()) and draw(st.booleans())))
        for i in range(1, n + 1))
    ancestors: dict[int, set[int]] = {}
    for t in tasks:  # ids ascend along every precedence
        ancestors[t.id] = set(t.after).union(*(ancestors[p] for p in t.after))
    corrections = tuple(Correction(k, i, draw(st.sampled_from([0.1, 0.7, 0.9, 1e8])))
                        for k in range(1, n + 1) for i in range(1, n + 1)
                        if k != i and i not in ancestors[k] and draw(st.integers(0, 3)) == 0)
    rules = ()
    if n >= 2 and draw(st.booleans()):
        rules = (AdjacentRule(1, 2), PositionRule(n, 1))
    return AssemblyProblem("decimals", tasks, draw(st.sampled_from([0.0, 0.1, 1.5, 1e9])),
                           corrections=corrections, preferences=rules,
                           first_pickup_is_change=draw(st.booleans()))


@settings(max_examples=60, deadline=None)
@given(decimal_problems())
def test_solver_is_exact_on_decimal_times(problem):
    feasible = [ids for ids in itertools.permutations(t.id for t in problem.tasks)
                if problem.is_feasible([problem.index_of[i] for i in ids])]
    times = {ids: exact_time(problem, ids) for ids in feasible}
    best = min(times.values())
    optimal = sorted(ids for ids, t in times.items() if t == best)
    s = hrc_asp.solve(problem)
    assert s.sequences == len(feasible)
    assert (s.optimal_time, s.max_time) == (float(best), float(max(times.values())))
    assert s.optimal_count == len(optimal)
    if len(optimal) <= 100:
        assert list(s.optimal_sequences) == optimal
    else:
        assert len(s.optimal_sequences) == 100 and set(s.optimal_sequences) <= set(optimal)
    assert s.mean_time == pytest.approx(float(sum(times.values()) / len(times)), rel=1e-12)
    wanted = {ids: t for ids, t in times.items() if not problem.is_unwanted(ids)}
    assert s.wanted_sequences == len(wanted)
    if wanted:
        assert s.best_wanted_time == float(min(wanted.values()))
        assert wanted[s.best_wanted_sequence] == min(wanted.values())
    else:
        assert s.best_wanted_time is None and s.best_wanted_sequence is None


def test_wide_time_range_solves_fast_and_small(peak_memory):
    problem = AssemblyProblem("wide", (Task(1, "a", 0.5, 1), Task(2, "b", 1e9, 1)), 0.0)
    with peak_memory() as peak:
        s = hrc_asp.solve(problem)
    assert (s.sequences, s.optimal_time) == (2, 1e9 + 0.5)
    assert peak.bytes < 2**20


# ---------------------------------------------------------------------- the memory estimate


def real_layers(problem: AssemblyProblem) -> list[int]:
    """The states of every layer of both of ``solve``'s DPs, as the DP builds them."""
    sizes = [layer.best.size for layer in solver._DynamicProgram(problem, None).run()]
    if problem.preferences:
        sizes += [layer.best.size
                  for layer in solver._DynamicProgram(problem, problem.constraints).run()]
    return sizes


@pytest.mark.parametrize(("n", "seed", "p", "k"), [
    (6, 0, 0.0, 0), (9, 1, 0.2, 0), (11, 2, 0.1, 0), (10, 3, 0.05, 3), (12, 5, 0.1, 4),
    (8, 7, 0.3, 4),
])
def test_estimate_counts_the_dp_states(n, seed, p, k):
    problem = hrc_asp.generate(n, seed, edge_probability=p, n_preferences=k)
    estimate = limits.estimate_dp(problem)
    real = real_layers(problem)
    assert estimate.complete and estimate.fits
    if not problem.preferences:  # exact for the DP over all sequences
        assert estimate.states == sum(real)
        assert estimate.largest_layer == max(real)
    else:  # an upper bound for the wanted DP (rules remove states the count keeps)
        everything = len(solver._DynamicProgram(problem, None).run())
        assert sum(real[:everything]) <= estimate.states
        assert estimate.states <= 1.2 * sum(real) + 10


def test_estimate_bytes_are_close_to_the_measured_peak(peak_memory):
    problem = hrc_asp.generate(16, 5, edge_probability=0.05, n_preferences=3)
    estimate = limits.estimate_dp(problem)
    with peak_memory() as peak:
        hrc_asp.solve(problem)
    assert 0.9 * peak.bytes <= estimate.bytes <= 1.5 * peak.bytes


def test_estimate_stops_early_and_small_when_over_the_budget(peak_memory):
    problem = hrc_asp.generate(30, 1, edge_probability=0.05)
    with peak_memory() as peak:
        estimate = limits.estimate_dp(problem, 64 * 2**20)
    assert not estimate.fits and not estimate.complete
    assert estimate.bytes > 64 * 2**20 and "64.0 MiB" in estimate.reason
    assert peak.bytes < 16 * 2**20
    with pytest.raises(SolverLimitError, match="memory limit"):
        hrc_asp.solve(problem, memory_limit=64 * 2**20)


def test_a_memory_limit_keeps_the_results():
    problem = hrc_asp.generate(9, 4, n_preferences=3)
    assert hrc_asp.solve(problem, memory_limit=2**30) == hrc_asp.solve(problem)
