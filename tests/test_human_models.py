"""The human models beyond one: Boltzmann-rational choice, fatigue presets, randomized humans."""

from __future__ import annotations

import math

import numpy as np
import pytest
from problems import AIRPLANE

from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.errors import ConfigurationError
from hrc_asp.humans import (
    FATIGUE_PRESETS,
    BoltzmannFatiguedHuman,
    BoltzmannHuman,
    Decision,
    FatiguedHuman,
    RandomizedHuman,
    get_human_model,
    make_human,
    quickest_wanted_task,
)
from hrc_asp.humans.boltzmann import boltzmann_probabilities, choice_costs, valid_tasks
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.parts import AdjacentRule, PositionRule, Task

# Three open tasks; task 3 may not be first (a position rule).
TINY = AssemblyProblem("tiny", (Task(1, "a", 1.0, 1), Task(2, "b", 2.0, 1),
                                Task(3, "c", 1.0, 1)), 0.0,
                       preferences=(PositionRule(3, 1),))


def tiny_decision(started: tuple[int, ...] = ()) -> Decision:
    return Decision(action_mask=np.array([True, True, True, False]), durations=(1.0, 2.0, 1.0),
                    done_mask=0, started=started, robot_busy=False, clock=0.0)


# ---------------------------------------------------------------- Boltzmann-rational human
def test_boltzmann_probabilities_by_hand():
    decision = tiny_decision()
    tasks = valid_tasks(decision)
    assert tasks == [0, 1, 2]
    # c = (1, 2, 1 + 1): task 3 first breaks the position rule (penalty 1).
    costs = choice_costs(TINY, decision, tasks, rule_penalty=1.0)
    assert costs.tolist() == [1.0, 2.0, 2.0]
    # beta = ln 2: weights exp(-ln2 * (c - 1)) = (1, 1/2, 1/2) -> (0.5, 0.25, 0.25).
    p = boltzmann_probabilities(costs, math.log(2))
    assert p == pytest.approx([0.5, 0.25, 0.25], abs=1e-12)
    # beta = 1: weights (1, e^-1, e^-1) / (1 + 2/e).
    z = 1 + 2 / math.e
    assert boltzmann_probabilities(costs, 1.0) == pytest.approx([1 / z, 1 / math.e / z,
                                                                 1 / math.e / z])
    assert boltzmann_probabilities(costs, 0.0) == pytest.approx([1 / 3] * 3)  # uniform
    # Not first any more: no rule is broken, c = d.
    later = choice_costs(TINY, tiny_decision(started=(1,)), tasks, rule_penalty=1.0)
    assert later.tolist() == [1.0, 2.0, 1.0]


def test_boltzmann_human_draws_by_one_uniform_from_the_reset_generator():
    human = make_human("boltzmann", TINY, beta=math.log(2), rule_penalty=1.0)
    for seed in range(30):
        human.reset(np.random.default_rng(seed))
        u = np.random.default_rng(seed).random()
        expected = 0 if u < 0.5 else 1 if u < 0.75 else 2  # cumulative (0.5, 0.75, 1)
        assert human.choose(tiny_decision()) == expected
    human.reset(np.random.default_rng(1))
    counts = np.bincount([human.choose(tiny_decision()) for _ in range(20000)], minlength=3)
    assert counts / 20000 == pytest.approx([0.5, 0.25, 0.25], abs=0.015)


def test_boltzmann_human_limits_and_wait():
    decision = tiny_decision()
    rational = make_human("boltzmann", TINY, beta=1e6)
    rational.reset(np.random.default_rng(0))
    # The quickest task that breaks no rule (task 1; task 3 is as quick but breaks the rule).
    assert all(rational.choose(decision) == 0 for _ in range(20))
    assert quickest_wanted_task(TINY, decision) == 0
    uniform = make_human("boltzmann", TINY, beta=0.0)
    uniform.reset(np.random.default_rng(0))
    counts = np.bincount([uniform.choose(decision) for _ in range(6000)], minlength=3)
    assert counts / 6000 == pytest.approx([1 / 3] * 3, abs=0.03)
    only_wait = Decision(action_mask=np.array([False, False, False, True]),
                         durations=(math.inf,) * 3, done_mask=0, started=(),
                         robot_busy=True, clock=0.0)
    assert uniform.choose(only_wait) == only_wait.wait


def test_rational_boltzmann_human_matches_the_preference_human_on_the_airplane():
    """With a large beta, each decision of preference-human rollouts gets the same task."""
    problem = AIRPLANE.replace(preferences=(AdjacentRule(2, 3), PositionRule(4, 1)))
    boltzmann = make_human("boltzmann", problem, beta=1e4)
    boltzmann.reset(np.random.default_rng(0))
    checked = 0
    for seed in range(3):
        team = TeamAssembly(problem, make_human("preference", problem),
                            TeamRules(stochastic=True))
        team.reset(np.random.default_rng(seed))
        rng = np.random.default_rng(100 + seed)
        finished = False
        while not finished:
            decision = team.decision()
            tasks = valid_tasks(decision)
            if tasks:
                costs = choice_costs(problem, decision, tasks, 100.0)
                if np.sum(costs == costs.min()) == 1:  # a unique quickest wanted task
                    assert boltzmann.choose(decision) == quickest_wanted_task(problem, decision)
                    checked += 1
            human = team.human.choose(decision)
            robot_tasks = np.flatnonzero(team.action_mask(ROBOT))
            _, finished = team.step({HUMAN: human, ROBOT: int(rng.choice(robot_tasks))})
    assert checked >= 6


def test_boltzmann_fatigued_human_rests_like_the_fatigued_human():
    human = make_human("boltzmann-fatigued", AIRPLANE, beta=1e6)
    assert isinstance(human, BoltzmannFatiguedHuman) and isinstance(human, FatiguedHuman)
    human.reset(np.random.default_rng(0))
    team = TeamAssembly(AIRPLANE, human)
    team.reset(np.random.default_rng(0))
    decision = team.decision()
    assert human.choose(decision) == quickest_wanted_task(AIRPLANE, decision)
    human.work(AIRPLANE.index_of[7], 30.0)  # F = 1 - exp(-0.02 * 0.7 * 30) = 0.3430 >= 0.3
    assert human.fatigue == pytest.approx(1 - math.exp(-0.42))
    tired = Decision(action_mask=decision.action_mask | np.eye(len(decision.action_mask),
                                                               dtype=bool)[-1],
                     durations=decision.durations, done_mask=0, started=(), robot_busy=True,
                     clock=0.0)
    assert human.choose(tired) == tired.wait
    assert FatiguedHuman(AIRPLANE).options == {k: v for k, v in human.options.items()
                                               if k in FatiguedHuman.defaults}


@pytest.mark.parametrize(("options", "message"), [
    ({"beta": -1.0}, "'beta' must be a finite number >= 0"),
    ({"beta": math.inf}, "'beta' must be a finite number >= 0"),
    ({"rule_penalty": "high"}, "'rule_penalty' must be a finite number >= 0"),
    ({"temperature": 1.0}, "unknown option 'temperature'"),
])
def test_boltzmann_options_are_checked(options, message):
    with pytest.raises(ConfigurationError, match=message):
        make_human("boltzmann", AIRPLANE, **options)


def robot_episode(human_model: str, options: dict, seed: int) -> tuple:
    """One RobotAssist episode (the human simulated by its model, the robot taking its first
    valid action): makespan, peak fatigue and the start order."""
    env = RobotAssistEnv(AIRPLANE, human_model=human_model, human_options=options,
                         invalid_action="raise")
    _, info = env.reset(seed=seed)
    finished = False
    while not finished:
        _, _, finished, truncated, info = env.step(int(np.flatnonzero(info["action_mask"])[0]))
        assert not truncated
    return info["makespan"], info["peak_fatigue"], tuple(env.sequence())


def test_boltzmann_human_is_deterministic_under_a_seed_in_the_environment():
    assert robot_episode("boltzmann", {"beta": 0.2}, 3) == robot_episode("boltzmann",
                                                                         {"beta": 0.2}, 3)
    # The draws do change the episode.
    assert len({robot_episode("boltzmann", {"beta": 0.2}, seed) for seed in range(6)}) > 1


# ---------------------------------------------------------------- fatigue presets
# Task 7 (load 0.7) for 10 t.u. from rest, then 10 t.u. idle:
# F1 = 1 - exp(-lambda * 0.7 * 10), F2 = F1 exp(-mu * 10).
@pytest.mark.parametrize(("name", "rates", "after_work", "after_rest"), [
    ("fatigued-fast", (0.04, 0.05), 0.244216, 0.148125),            # 1 - e^-0.28; x e^-0.5
    ("fatigued-slow", (0.01, 0.05), 0.067606, 0.041005),            # 1 - e^-0.07; x e^-0.5
    ("fatigued-slow-recovery", (0.02, 0.025), 0.130642, 0.101744),  # 1 - e^-0.14; x e^-0.25
    ("fatigued-fast-recovery", (0.02, 0.10), 0.130642, 0.048060),   # 1 - e^-0.14; x e^-1
])
def test_fatigue_presets_by_hand(name, rates, after_work, after_rest):
    human = make_human(name, AIRPLANE)
    assert isinstance(human, FatiguedHuman)
    assert (human.options["fatigue_rate"], human.options["recovery_rate"]) == rates
    for key in ("slowdown", "fatigue_limit", "rest_threshold"):
        assert human.options[key] == FatiguedHuman.defaults[key]
    human.reset(np.random.default_rng(0))
    human.work(AIRPLANE.index_of[7], 10.0)
    assert human.fatigue == pytest.approx(after_work, abs=1e-6)
    human.rest(10.0)
    assert human.fatigue == pytest.approx(after_rest, abs=1e-6)


def test_presets_are_registered_and_take_their_file_table():
    assert [get_human_model(p.name) for p in FATIGUE_PRESETS] == list(FATIGUE_PRESETS)
    problem = AIRPLANE.replace(human={"model": "fatigued-fast", "recovery_rate": 0.2})
    human = make_human(None, problem)
    assert (human.options["fatigue_rate"], human.options["recovery_rate"]) == (0.04, 0.2)
    assert FatiguedHuman.defaults["fatigue_rate"] == 0.02  # the default model is unchanged


# ---------------------------------------------------------------- randomized humans
RANDOM = {"fatigue_rate": "uniform(0.01, 0.04)", "recovery_rate": "choice(0.025, 0.05, 0.1)"}


def test_randomized_draws_by_hand_from_the_reset_generator():
    human = make_human("randomized", AIRPLANE, **RANDOM, slowdown=0.0)
    assert isinstance(human, RandomizedHuman) and isinstance(human.inner, FatiguedHuman)
    for seed in range(10):
        human.reset(np.random.default_rng(seed))
        copy = np.random.default_rng(seed)  # options are drawn in name order
        rate = 0.01 + 0.03 * copy.random()
        recovery = (0.025, 0.05, 0.1)[int(copy.integers(3))]
        assert human.drawn == pytest.approx({"fatigue_rate": rate, "recovery_rate": recovery})
        assert human.inner.options["fatigue_rate"] == pytest.approx(rate)
        assert human.inner.options["slowdown"] == 0.0
        human.work(AIRPLANE.index_of[7], 10.0)  # the drawn rate drives the equations
        assert human.fatigue == pytest.approx(1 - math.exp(-rate * 7.0))
        human.rest(4.0)
        assert human.fatigue == pytest.approx((1 - math.exp(-rate * 7.0))
                                              * math.exp(-recovery * 4.0))


def test_randomized_is_deterministic_and_stays_in_range():
    def draws(seed, n=200):
        human = make_human("randomized", AIRPLANE, **RANDOM)
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(n):
            human.reset(rng)
            out.append((human.drawn["fatigue_rate"], human.drawn["recovery_rate"]))
        return out

    first = draws(5)
    assert first == draws(5)
    assert first != draws(6)
    rates = [r for r, _ in first]
    assert all(0.01 <= r <= 0.04 for r in rates)
    assert max(rates) - min(rates) > 0.02  # spread over the range, not stuck
    assert {c for _, c in first} == {0.025, 0.05, 0.1}


def test_randomized_python_forms_and_problem_file_table():
    human = make_human("randomized", AIRPLANE, inner="boltzmann",
                       beta={"low": 0.5, "high": 2.0}, rule_penalty=[10.0, 50.0])
    assert isinstance(human.inner, BoltzmannHuman)
    human.reset(np.random.default_rng(0))
    assert 0.5 <= human.drawn["beta"] <= 2.0 and human.drawn["rule_penalty"] in (10.0, 50.0)
    problem = AIRPLANE.replace(human={"model": "randomized", "inner": "fatigued-fast",
                                      "recovery_rate": "uniform(0.02, 0.08)"})
    human = make_human(None, problem)
    assert human.inner_model is get_human_model("fatigued-fast")
    human.reset(np.random.default_rng(0))
    assert human.inner.options["fatigue_rate"] == 0.04
    assert 0.02 <= human.inner.options["recovery_rate"] <= 0.08


@pytest.mark.parametrize(("options", "message"), [
    ({"fatigue_rate": "uniform(0.04, 0.01)"}, "LOW <= HIGH"),
    ({"fatigue_rate": "uniform(0.01)"}, "LOW <= HIGH"),
    ({"fatigue_rate": "choice(a, b)"}, "takes numbers"),
    ({"fatigue_limit": "choice(0.5, 2.0)"}, "'fatigue_limit' is a fatigue level"),
    ({"fatigue_rate": "uniform(-0.1, 0.1)"}, "must be a finite number >= 0"),
    ({"fatigue_rate": {"low": 0.1}}, "a uniform distribution is"),
    ({"fatigue_rte": 0.1}, "unknown option 'fatigue_rte'"),
    ({"inner": "randomized"}, "cannot be randomized itself"),
    ({"inner": "nobody"}, "unknown human model 'nobody'"),
])
def test_randomized_options_are_checked(options, message):
    with pytest.raises(ConfigurationError, match=message):
        make_human("randomized", AIRPLANE, **options)


def test_a_problem_file_cannot_name_a_module_as_inner_model():
    problem = AIRPLANE.replace(human={"model": "randomized", "inner": "os:System"})
    with pytest.raises(ConfigurationError, match="not a module:Class"):
        make_human(None, problem)


def test_randomized_human_in_the_environment_is_seeded():
    assert robot_episode("randomized", RANDOM, 2) == robot_episode("randomized", RANDOM, 2)
    # Other humans, other fatigue.
    assert len({robot_episode("randomized", RANDOM, seed)[1] for seed in range(5)}) > 1
