"""Planning at product size: the DP's optimum where it fits, the local search beyond (hard
rules kept, work bounded), warm starts never worse, the solver's answers unchanged."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

import hrc_asp
from hrc_asp.errors import ProblemWarning
from hrc_asp.policies.model_based import ModelBased
from hrc_asp.policies.model_based import search_planner as sp
from hrc_asp.policies.model_based.costs import StepCosts
from hrc_asp.policies.model_based.planner import Model, known_model, plan
from hrc_asp.policies.model_based.preferences import broken_rules
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.product import generate_product
from hrc_asp.solver.dp import IntegerTimes
from hrc_asp.solver.local_search import (
    SequenceCosts,
    construct,
    construct_costs,
    improve,
    improve_costs,
)


def true_model(problem: AssemblyProblem, rng: np.random.Generator | None = None,
               rules: int = 0) -> Model:
    """A problem's own step costs and precedence (a test's known model; the learner never reads
    a problem), with ``rules`` random soft penalties of each kind and the problem's
    preferences as forbidden rules."""
    n = problem.n_tasks
    known = known_model(problem)
    costs, prereq, forbidden = known.costs, known.prereq, known.forbidden
    penalty = np.zeros((3, n, n))
    if rng is not None:
        scale = float(np.mean(problem.times.base))
        for kind in range(3):
            penalty[kind].flat[rng.choice(n * n, rules, replace=False)] = scale
    return Model(costs, prereq, tuple(penalty), tuple(forbidden))


def full_cost(model: Model, sequence: list[int]) -> float:
    return model.costs.sequence_time(sequence) + sp._penalty(
        model, sequence, np.zeros(model.n_tasks, dtype=bool), -1)


def obeys(model: Model, sequence: list[int]) -> bool:
    """Every task once, after its prerequisites, and no forbidden rule broken."""
    n = model.n_tasks
    done = np.zeros(n, dtype=bool)
    for a in sequence:
        if done[a] or (model.prereq[a] & ~done).any():
            return False
        done[a] = True
    return bool(done.all()) and not np.stack(model.forbidden).ravel()[
        broken_rules(sequence, n)].any()


def planner(**options) -> sp.Planner:
    hp = {"max_states": 1, "beam_width": 50, "search_work": 300_000, "warm_work": 100_000,
          "skip_tolerance": 0.0, **options}
    return sp.Planner(**hp)


def without_middle_positions(model: Model) -> Model:
    """The model with position penalties only at the first and the last position (those the
    search's moves see)."""
    position = model.penalty[0].copy()
    position[:, 1:-1] = 0.0
    return Model(model.costs, model.prereq, (position, *model.penalty[1:]), model.forbidden)


@pytest.mark.parametrize("seed", range(6))
def test_the_search_finds_the_dp_optimum_where_the_dp_fits(seed):
    problem = hrc_asp.generate(11, seed, n_preferences=4)
    model = true_model(problem)  # the problem's rules forbidden, no soft penalty
    exact = plan(model, max_states=10**6)
    assert exact.exact
    found = planner(search_work=3_000_000).plan(model)  # max_states 1: the search, no DP
    assert not found.exact and obeys(model, found.sequence)
    assert full_cost(model, found.sequence) == pytest.approx(full_cost(model, exact.sequence))
    # where the DP fits, the planner is the DP
    assert planner(max_states=10**6).plan(model) == exact


@pytest.mark.parametrize("seed", range(4))
def test_the_search_finds_the_optimum_with_penalties(seed):
    problem = hrc_asp.generate(8, seed, n_preferences=3)
    model = without_middle_positions(true_model(problem, np.random.default_rng(seed), rules=3))
    best = min(full_cost(model, list(s)) for s in itertools.permutations(range(8))
               if obeys(model, list(s)))
    found = planner(search_work=1_000_000).plan(model)
    assert obeys(model, found.sequence) and full_cost(model, found.sequence) == \
        pytest.approx(best)


def test_a_plan_from_a_state_completes_it_by_the_search():
    problem = hrc_asp.generate(11, 3, n_preferences=4)
    model = without_middle_positions(true_model(problem, np.random.default_rng(1), rules=3))
    prefix = plan(model, max_states=10**6).sequence[:4]
    done = np.zeros(11, dtype=bool)
    done[prefix] = True
    best = min(full_cost(model, prefix + list(s)) for s in itertools.permutations(
        [a for a in range(11) if a not in prefix]) if obeys(model, prefix + list(s)))
    found = planner(search_work=3_000_000).plan(model, done=done, last=prefix[-1])
    assert sorted(prefix + found.sequence) == list(range(11))
    assert full_cost(model, prefix + found.sequence) == pytest.approx(best)


@pytest.mark.parametrize("n", [110, 150])
def test_at_product_size_a_plan_obeys_every_hard_rule_on_bounded_work(n):
    problem = generate_product(n, 1, n_preferences=6)
    model = true_model(problem, np.random.default_rng(n), rules=20)
    search = planner(max_states=500, search_work=400_000)
    found = search.plan(model)
    assert found is not None and search.too_large and obeys(model, found.sequence)
    assert search.last_work == 400_000  # counted moves, not seconds
    assert found.penalty == pytest.approx(sp._penalty(model, found.sequence,
                                                      np.zeros(n, dtype=bool), -1))


def test_a_cycle_of_forbidden_before_rules_leaves_no_plan():
    problem = hrc_asp.generate(30, 0, edge_probability=0.0, n_preferences=0)
    model = true_model(problem)
    forbidden = np.zeros((3, 30, 30), dtype=bool)
    forbidden[2, 0, 1] = forbidden[2, 1, 2] = forbidden[2, 2, 0] = True
    model = Model(model.costs, model.prereq, model.penalty, tuple(forbidden))
    assert planner().plan(model) is None


def test_a_warm_start_is_never_worse_than_its_start():
    problem = generate_product(100, 2, n_preferences=4)
    rng = np.random.default_rng(0)
    model = true_model(problem, rng, rules=10)
    search = planner(max_states=300, search_work=20_000, warm_work=5_000)
    first = search.plan(model)
    for _ in range(5):  # models drawn around it, each warm-started from the plan before
        costs = model.costs
        moved = Model(StepCosts(costs.base * rng.uniform(0.9, 1.1, costs.base.shape),
                                costs.corrections, costs.transition * 1.05), model.prereq,
                      model.penalty, model.forbidden)
        before = full_cost(moved, first.sequence)
        found = search.plan(moved)
        assert search.last_work == 5_000 and obeys(moved, found.sequence)
        assert full_cost(moved, found.sequence) <= before + 1e-9
        first = found
    # a model that did not move is not searched again
    assert search.plan(moved) == found and search.last_work == 0


def test_a_remembered_wanted_sequence_is_a_start():
    problem = generate_product(60, 0, n_preferences=0)
    model = true_model(problem)
    good = plan(model, max_states=300, beam_width=300).sequence
    search = planner(search_work=0, warm_work=0)
    search.remember(good)
    found = search.plan(model)
    assert full_cost(model, found.sequence) <= full_cost(model, good) + 1e-9


def arrays_of(problem: AssemblyProblem) -> SequenceCosts:
    """A problem's integer times and wanted orders as the arrays the local search takes."""
    times = IntegerTimes(problem)
    setup = np.array(times.setup, dtype=np.int64)
    held = np.array(problem.times.setup_of, dtype=np.int64)
    c = problem.constraints
    return SequenceCosts(int(sum(times.base)), np.vstack([setup[held], setup[0]]),
                         times.corrections, c.wanted_prerequisites, c.forbidden_after,
                         c.forbidden_positions)


@pytest.mark.parametrize("problem", [hrc_asp.generate(24, 5, n_preferences=6),
                                     hrc_asp.generate(40, 2, correction_density=0.8),
                                     generate_product(48, 0, n_preferences=4)],
                         ids=lambda p: p.name)
def test_the_search_on_arrays_gives_the_problems_answers(problem):
    costs = arrays_of(problem)
    start = construct(problem, seed=2)
    assert construct_costs(costs, seed=2) == start
    assert improve_costs(costs, start, work=500_000, seed=3) == \
        improve(problem, start, work=500_000, seed=3)


def test_the_learner_plans_a_48_task_product_on_bounded_work_without_a_beam():
    problem = generate_product(48, 0, n_preferences=3)
    works: list[int] = []
    original = sp.Planner.plan

    def counted(self, *args, **kwargs):
        found = original(self, *args, **kwargs)
        works.append(self.last_work)
        return found

    sp.Planner.plan = counted
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", ProblemWarning)
            result = ModelBased(problem, 0).learn(30)
    finally:
        sp.Planner.plan = original
    hp = ModelBased.defaults
    assert len(result.records) == 30 and all(r.finished for r in result.records)
    assert 29 <= len(works) <= 2 * 29 and max(works) <= hp["search_work"]
    assert sum(works) <= 29 * hp["search_work"]

