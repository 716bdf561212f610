"""The team optimum at product size: CP-SAT's bound, replayed schedules, the ``auto`` method."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hrc_asp
from hrc_asp.cli import main
from hrc_asp.errors import ConfigurationError
from hrc_asp.humans import make_human
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly
from hrc_asp.problem.hrc_data import derive_hrc
from hrc_asp.solver.team import solve_team
from hrc_asp.solver.team_cpsat import greedy_plan, team_lower_bound
from hrc_asp.solver.team_replay import Replayer

# A human who tires quickly, so that the fatigue limit binds and the human must rest.
TIRING = {"fatigue_rate": 0.08, "recovery_rate": 0.1, "slowdown": 1.0, "fatigue_limit": 0.5}


def _replayed(problem, human_name, options, actions, seed=0):
    """The summary of ``actions`` played through a fresh TeamAssembly."""
    team = TeamAssembly(problem, make_human(human_name, problem, **options),
                        TeamRules().deterministic())
    team.reset(np.random.default_rng(seed))
    for joint in actions:
        team.step(dict(joint))
    return team


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(4, 7), seed=st.integers(0, 10_000),
       human=st.sampled_from(["fatigued", "tiring", "preference", "adaptive", "boltzmann"]),
       conflict=st.sampled_from(["redecide", "wait"]), constraint=st.booleans())
def test_the_cpsat_bound_is_at_most_the_exact_optimum(n, seed, human, conflict, constraint):
    problem = with_hrc(hrc_asp.generate(n, seed), seed)
    name, options = ("fatigued", TIRING) if human == "tiring" else (human, {})
    rules = TeamRules(conflict_rule=conflict, fatigue_constraint=constraint)
    exact = solve_team(problem, name, options, rules=rules, time_limit=60, method="bnb")
    assert exact.optimal
    bound = team_lower_bound(problem, make_human(name, problem, **options), rules,
                             time_limit=5)
    if exact.makespan is None:
        return  # nothing wanted: any bound is right
    assert bound <= exact.makespan + 1e-9
    assert bound > 0


def test_the_bound_is_close_on_the_airplane():
    """The relaxation's bound beside the fatigued human is within 5 % of the optimum 45."""
    problem = hrc_asp.load_problem("airplane")
    bound = team_lower_bound(problem, make_human("fatigued", problem), time_limit=15)
    assert 0.95 * 45.0 <= bound <= 45.0 + 1e-9


def test_a_cpsat_answer_replays_to_its_makespan_and_is_wanted():
    problem = with_hrc(hrc_asp.problem.product.generate_product(14, 3), 3)
    found = solve_team(problem, "fatigued", TIRING, time_limit=4, method="cpsat")
    assert found.makespan is not None and not found.unwanted
    assert found.lower_bound <= found.makespan
    team = _replayed(problem, "fatigued", TIRING, found.actions)
    assert team.finished and not team.unwanted
    assert math.isclose(team.clock, found.makespan)
    assert math.isclose(team.peak_fatigue, found.peak_fatigue)
    assert {agent: [list(w) for w in works] for agent, works in team.schedule().items()} \
        == found.schedule


def test_a_plan_replays_whatever_its_lists():
    """Every plan replays to a finished assembly, even lists that ignore precedence."""
    problem = with_hrc(hrc_asp.problem.product.generate_product(12, 1), 1)
    replayer = Replayer(problem, make_human("fatigued", problem), TeamRules(), 0)
    plan = greedy_plan(problem)
    reversed_plan = type(plan)({agent: tuple(reversed(q)) for agent, q in plan.queues.items()},
                               plan.holds)
    for candidate in (plan, reversed_plan):
        replay = replayer(candidate)
        team = _replayed(problem, "fatigued", {}, replay.actions)
        assert team.finished and math.isclose(team.clock, replay.makespan)
        tasks = sorted(w[0] for works in replay.schedule.values() for w in works)
        assert tasks == sorted(problem.task_ids)


@pytest.mark.parametrize("human", ["fatigued", "fatigued-fast", "adaptive"])
def test_auto_keeps_the_exact_answers_on_the_airplane(human):
    auto = solve_team("airplane", human, time_limit=60)
    exact = solve_team("airplane", human, time_limit=60, method="bnb")
    assert auto.optimal and exact.optimal
    assert auto.makespan == exact.makespan
    assert auto.actions == exact.actions
    if human == "fatigued":
        assert auto.makespan == pytest.approx(45.0)


def test_auto_beyond_the_exact_size_bounds_and_beats_the_exact_search():
    """At 20 tasks the exact search alone, in the same seconds, ends higher and bounds lower."""
    problem = with_hrc(hrc_asp.problem.product.generate_product(20, 0))
    auto = solve_team(problem, "fatigued", time_limit=6)
    exact = solve_team(problem, "fatigued", time_limit=6, method="bnb")
    assert auto.makespan < exact.makespan
    assert auto.lower_bound > exact.lower_bound
    assert auto.lower_bound <= auto.makespan


def test_an_unknown_method_is_refused():
    with pytest.raises(ConfigurationError, match="method must be one of"):
        solve_team("airplane", "fatigued", method="exhaustive")


def test_solve_team_cli_takes_the_cpsat_method(capsys):
    assert main(["solve", "airplane", "--team", "--method", "cp-sat", "--time-limit", "2",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["status"] in ("optimal", "feasible")
    assert doc["makespan"] >= 45.0 - 1e-9
    assert doc["lower_bound"] <= doc["makespan"]
    assert {ROBOT, HUMAN} <= set(doc["actions"][0])


def with_hrc(problem, seed=0):
    """``problem`` with derived HRC data keyed by its name and ``seed``."""
    return derive_hrc(problem, f"{problem.name}+hrc:{seed}")
