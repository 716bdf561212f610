"""Each human model's equations and rules, by hand: fatigue and recovery (the fatigued human and
its presets), the Boltzmann-rational choice, the randomized human's draws, and the adaptive
human who leaves a task the robot plans to take to the robot with probability
``adaptability`` (Nikolaidis, Hsu and Srinivasa 2017). What every model promises is
``test_human_models.py``'s."""

from __future__ import annotations

import math

import numpy as np
import pytest
from episodes import robot_assist_episode
from problems import AIRPLANE, TINY

import hrc_asp
from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.humans import (
    AdaptiveHuman,
    BoltzmannFatiguedHuman,
    Decision,
    FatiguedHuman,
    RandomizedHuman,
    make_human,
    quickest_wanted_task,
)
from hrc_asp.humans.adaptive import alternative_to
from hrc_asp.humans.boltzmann import boltzmann_probabilities, choice_costs, valid_tasks
from hrc_asp.humans.fatigue import fatigue_after_rest, fatigue_after_work, slowed_duration
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly
from hrc_asp.policies.team import GreedyRobotPolicy, play_team_episode
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.parts import AdjacentRule, PositionRule

T1, T7, T8 = (AIRPLANE.index_of[i] for i in (1, 7, 8))  # the airplane's open tasks at the start
WAIT = AIRPLANE.n_tasks
RANDOM = {"fatigue_rate": "uniform(0.01, 0.04)", "recovery_rate": "choice(0.025, 0.05, 0.1)"}


def tiny_decision(started: tuple[int, ...] = (), robot_plan: int | None = None) -> Decision:
    """TINY's first decision: its three tasks open (times 1, 2 and 1), WAIT not valid."""
    return Decision(action_mask=np.array([True, True, True, False]), durations=(1.0, 2.0, 1.0),
                    done_mask=0, started=started, robot_busy=False, clock=0.0,
                    robot_plan=robot_plan)


def first_decision(robot_plan: int | None) -> Decision:
    """The airplane's first decision: tasks 1, 7 and 8 open, human times 10, 11 and 9."""
    team = TeamAssembly(AIRPLANE, make_human("fatigued", AIRPLANE))
    team.reset(np.random.default_rng(0))
    return team.decision(robot_plan)


class CountingRng:
    """A generator that counts its ``random()`` calls."""

    def __init__(self, seed: int) -> None:
        self.generator = np.random.default_rng(seed)
        self.calls = 0

    def random(self) -> float:
        self.calls += 1
        return float(self.generator.random())


# ---------------------------------------------------------------- fatigue and recovery
def test_fatigue_accumulates_exponentially_with_load():
    # F = 1 - (1 - 0.2) exp(-0.02 * 0.5 * 10) = 1 - 0.8 * 0.904837 = 0.276130
    assert fatigue_after_work(0.2, 0.5, 0.02, 10) == pytest.approx(0.276130, abs=1e-6)
    # From rest, load 1, rate 0.1, 5 t.u.: 1 - exp(-0.5) = 0.393469
    assert fatigue_after_work(0.0, 1.0, 0.1, 5) == pytest.approx(0.393469, abs=1e-6)
    assert fatigue_after_work(0.3, 0.0, 0.02, 100) == pytest.approx(0.3)  # no load: no change
    # Two halves equal the whole (the closed form composes).
    half = fatigue_after_work(fatigue_after_work(0.1, 0.6, 0.03, 4), 0.6, 0.03, 4)
    assert half == pytest.approx(fatigue_after_work(0.1, 0.6, 0.03, 8))


def test_fatigue_recovers_exponentially_and_slows_the_human():
    # F = 0.3 exp(-0.05 * 4) = 0.3 * 0.818731 = 0.245619
    assert fatigue_after_rest(0.3, 0.05, 4) == pytest.approx(0.245619, abs=1e-6)
    assert fatigue_after_rest(0.0, 0.05, 10) == 0.0
    assert slowed_duration(10.0, 0.3, 0.5) == pytest.approx(11.5)
    assert slowed_duration(10.0, 0.0, 0.5) == 10.0


def test_fatigued_human_state_and_judgement():
    human = make_human("fatigued", AIRPLANE)
    human.reset(np.random.default_rng(0))
    human.work(AIRPLANE.index_of[7], 11.0)  # load 0.7
    assert human.fatigue == pytest.approx(1 - math.exp(-0.02 * 0.7 * 11))
    assert human.duration(0, 10.0) == pytest.approx(10.0 * (1 + 0.5 * human.fatigue))
    before = human.fatigue
    human.rest(10.0)
    assert human.fatigue == pytest.approx(before * math.exp(-0.5))
    human.reset(np.random.default_rng(0))
    assert human.fatigue == 0.0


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


# ---------------------------------------------------------------- randomized humans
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


def test_randomized_draws_repeat_under_a_seed_and_stay_in_range():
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


def test_randomized_adaptability_by_hand():
    human = make_human("randomized", AIRPLANE, inner="adaptive",
                       adaptability="uniform(0.3,1.0)")
    for seed in range(10):
        rng = np.random.default_rng(seed)
        human.reset(rng)
        copy = np.random.default_rng(seed)
        alpha = 0.3 + 0.7 * copy.random()  # the only distribution: one draw
        assert human.drawn == pytest.approx({"adaptability": alpha})
        assert isinstance(human.inner, AdaptiveHuman)
        assert human.inner.adaptability == pytest.approx(alpha)
        # The inner human draws its choice from the same generator, next in line.
        u = copy.random()
        assert human.choose(first_decision(T8)) == (T1 if u < alpha else T8)


# ---------------------------------------------------------------- the adaptive human's rule
def adaptive(alpha: float, seed: int = 0, problem: AssemblyProblem = AIRPLANE) -> AdaptiveHuman:
    human = make_human("adaptive", problem, adaptability=alpha)
    human.reset(np.random.default_rng(seed))
    return human


def test_first_airplane_decision_by_hand():
    decision = first_decision(None)
    assert np.flatnonzero(decision.action_mask).tolist() == [T1, T7, T8]  # WAIT is not valid
    assert (decision.durations[T1], decision.durations[T7], decision.durations[T8]) == (
        10.0, 11.0, 9.0)
    # The fatigued human takes task 8 (quickest); without it, task 1 (10 < 11).
    assert FatiguedHuman(AIRPLANE).choose(decision) == T8
    assert alternative_to(AIRPLANE, decision, T8) == T1
    # alpha = 1: the robot plans task 8, the human leaves it and takes task 1.
    assert adaptive(1.0).choose(first_decision(T8)) == T1
    # A plan that is not the human's task, WAIT or no plan: the human keeps task 8.
    for plan in (T1, T7, WAIT, None):
        assert adaptive(1.0).choose(first_decision(plan)) == T8
    # alpha = 0: it never leaves the task.
    assert adaptive(0.0).choose(first_decision(T8)) == T8


def test_the_alternative_is_the_quickest_wanted_other_task():
    # The human's choice is task 1 (time 1); task 3 is as quick but may not be first, so with
    # task 1 left to the robot the human takes task 2 (time 2), not task 3.
    decision = tiny_decision(robot_plan=0)
    assert quickest_wanted_task(TINY, decision) == 0
    assert adaptive(1.0, problem=TINY).choose(decision) == 1
    # Only task 3 besides the planned one: it breaks the rule, yet it is the only other task.
    only_c = Decision(action_mask=np.array([True, False, True, False]),
                      durations=(1.0, math.inf, 1.0), done_mask=0, started=(),
                      robot_busy=False, clock=0.0, robot_plan=0)
    assert adaptive(1.0, problem=TINY).choose(only_c) == 2


def test_wait_when_it_is_the_only_alternative_and_none_without_one():
    waits = Decision(action_mask=np.array([True, False, False, True]),
                     durations=(1.0, math.inf, math.inf), done_mask=0, started=(),
                     robot_busy=False, clock=0.0, robot_plan=0)
    assert alternative_to(TINY, waits, 0) == 3
    assert adaptive(1.0, problem=TINY).choose(waits) == 3
    # Neither another task nor WAIT: the human keeps the task, and draws nothing.
    alone = Decision(action_mask=np.array([True, False, False, False]),
                     durations=(1.0, math.inf, math.inf), done_mask=0, started=(),
                     robot_busy=False, clock=0.0, robot_plan=0)
    assert alternative_to(TINY, alone, 0) is None
    human = adaptive(0.5, problem=TINY)
    human.rng = CountingRng(0)
    assert human.choose(alone) == 0
    assert human.rng.calls == 0


def test_one_draw_decides_when_the_plan_matters():
    """With 0 < alpha < 1 the human adapts exactly when one uniform from its generator is
    below alpha."""
    for seed in range(40):
        u = np.random.default_rng(seed).random()
        human = adaptive(0.7, seed)
        assert human.choose(first_decision(T8)) == (T1 if u < 0.7 else T8)
    human = adaptive(0.7, 1)
    counts = np.bincount([human.choose(first_decision(T8)) for _ in range(4000)],
                         minlength=AIRPLANE.n_tasks)
    assert counts[T1] / 4000 == pytest.approx(0.7, abs=0.03)
    assert counts[T1] + counts[T8] == 4000


def test_the_resting_rule_is_the_fatigued_humans():
    human = adaptive(1.0)
    human.work(T7, 30.0)  # F = 1 - exp(-0.02 * 0.7 * 30) = 0.343 >= rest threshold 0.3
    assert human.fatigue == pytest.approx(1 - math.exp(-0.42))
    decision = first_decision(None)
    tired = Decision(action_mask=decision.action_mask | (np.arange(WAIT + 1) == WAIT),
                     durations=decision.durations, done_mask=0, started=(), robot_busy=True,
                     clock=0.0, robot_plan=WAIT)  # a busy robot can only WAIT
    assert human.choose(tired) == WAIT


# ---------------------------------------------------------------- the adaptive human's draws
def greedy_team_episode(human: AdaptiveHuman, problem: AssemblyProblem, seed: int,
                        stochastic: bool = False) -> tuple[list[tuple], TeamAssembly]:
    """A team episode beside the greedy robot, the human seeing its plan; per decision
    (plan, the fatigued human's choice, the alternative, the human's choice, draws so far)."""
    team = TeamAssembly(problem, human, TeamRules(stochastic=stochastic))
    team.reset(np.random.default_rng(seed))
    counter = CountingRng(100 + seed)
    human.rng = counter
    robot = GreedyRobotPolicy(problem)
    steps: list[tuple] = []
    finished = False
    while not finished:
        mask = team.action_mask(ROBOT)
        plan = robot.action_for(team.done_mask, team.tools[ROBOT], mask)
        decision = team.decision(plan)
        own = FatiguedHuman.choose(human, decision)
        alternative = alternative_to(problem, decision, own) if own != team.wait else None
        chosen = human.choose(decision)
        steps.append((plan, own, alternative, chosen, counter.calls))
        _, finished = team.step({ROBOT: plan, HUMAN: chosen})
    return steps, team


GENERATED = [hrc_asp.generate(n, seed) for n in (6, 8, 10) for seed in range(6)]


def test_draws_happen_only_when_the_plan_matters():
    checked = 0
    for problem in GENERATED:
        human = make_human("adaptive", problem, adaptability=0.5)
        steps, _ = greedy_team_episode(human, problem, 0)
        calls = 0
        for plan, own, alternative, chosen, after in steps:
            matters = plan == own != problem.n_tasks and alternative is not None
            assert after == calls + matters
            calls = after
            assert chosen in ((own, alternative) if matters else (own,))
            checked += matters
    assert checked >= 5  # the greedy robot plans the human's task now and then


@pytest.mark.parametrize("alpha", [0.0, 1.0])
def test_alpha_zero_and_one_never_draw(alpha):
    for problem in GENERATED[:6]:
        human = make_human("adaptive", problem, adaptability=alpha)
        steps, _ = greedy_team_episode(human, problem, 0)
        assert steps[-1][-1] == 0
        for plan, own, alternative, chosen, _ in steps:
            adapts = alpha == 1.0 and plan == own and alternative is not None
            assert chosen == (alternative if adapts else own)


@pytest.mark.parametrize("stochastic", [False, True])
def test_alpha_zero_is_the_fatigued_human(stochastic):
    for seed in range(4):
        fatigued = robot_assist_episode("fatigued", {}, seed, stochastic)
        assert robot_assist_episode("adaptive", {"adaptability": 0.0}, seed,
                                    stochastic) == fatigued
        assert fatigued[3] >= 1  # the robot planned the human's task: the plan mattered
        # With alpha = 1 the human leaves that task to the robot: another episode.
        assert robot_assist_episode("adaptive", {"adaptability": 1.0}, seed,
                                    stochastic)[4] != fatigued[4]


# ---------------------------------------------------------------- the adaptive human's conflicts
def team_conflicts(problem: AssemblyProblem, model: str, options: dict) -> int:
    """Conflicts in one (deterministic) team episode beside the greedy robot."""
    env = hrc_assembly_v0.parallel_env(problem, human_model=model, human_options=options,
                                       invalid_action="raise")
    return play_team_episode(env, GreedyRobotPolicy(problem), None, 0)["conflicts"]


def test_an_adaptive_human_conflicts_less_with_the_greedy_robot():
    # On the airplane the greedy robot (critical path first) never picks the human's task.
    assert team_conflicts(AIRPLANE, "fatigued", {}) == 0
    assert team_conflicts(AIRPLANE, "adaptive", {"adaptability": 1.0}) == 0
    fatigued = [team_conflicts(p, "fatigued", {}) for p in GENERATED]
    adapting = [team_conflicts(p, "adaptive", {"adaptability": 1.0}) for p in GENERATED]
    assert all(a <= f for a, f in zip(adapting, fatigued, strict=True))
    assert sum(adapting) < sum(fatigued)


def test_with_alpha_one_a_conflict_means_the_human_had_no_other_choice():
    conflicts = 0
    for problem in GENERATED:
        steps, team = greedy_team_episode(make_human("adaptive", problem, adaptability=1.0),
                                          problem, 0)
        for plan, own, alternative, chosen, _ in steps:
            if plan == chosen != problem.n_tasks:
                assert chosen == own and alternative is None
                conflicts += 1
        assert team.conflicts == sum(plan == chosen != problem.n_tasks
                                     for plan, _, _, chosen, _ in steps)
    assert conflicts >= 1  # such decisions do occur
