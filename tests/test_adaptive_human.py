"""The adaptive human: the fatigued human who leaves a task the robot plans to take to the robot
with probability ``adaptability`` (Nikolaidis, Hsu and Srinivasa 2017)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from problems import AIRPLANE

import hrc_asp
from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.errors import ConfigurationError
from hrc_asp.humans import (
    AdaptiveHuman,
    Decision,
    FatiguedHuman,
    RandomizedHuman,
    get_human_model,
    make_human,
    quickest_wanted_task,
)
from hrc_asp.humans.adaptive import alternative_to
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly
from hrc_asp.policies.team import GreedyRobotPolicy, play_team_episode
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.parts import PositionRule, Task

T1, T7, T8 = (AIRPLANE.index_of[i] for i in (1, 7, 8))  # the airplane's open tasks at the start
WAIT = AIRPLANE.n_tasks

# Three open tasks; task 3 may not be first (a position rule).
TINY = AssemblyProblem("tiny", (Task(1, "a", 1.0, 1), Task(2, "b", 2.0, 1),
                                Task(3, "c", 1.0, 1)), 0.0,
                       preferences=(PositionRule(3, 1),))


class CountingRng:
    """A generator that counts its ``random()`` calls."""

    def __init__(self, seed: int) -> None:
        self.generator = np.random.default_rng(seed)
        self.calls = 0

    def random(self) -> float:
        self.calls += 1
        return float(self.generator.random())


def first_decision(robot_plan: int | None) -> Decision:
    """The airplane's first decision: tasks 1, 7 and 8 open, human times 10, 11 and 9."""
    team = TeamAssembly(AIRPLANE, make_human("fatigued", AIRPLANE))
    team.reset(np.random.default_rng(0))
    return team.decision(robot_plan)


def adaptive(alpha: float, seed: int = 0, problem: AssemblyProblem = AIRPLANE) -> AdaptiveHuman:
    human = make_human("adaptive", problem, adaptability=alpha)
    human.reset(np.random.default_rng(seed))
    return human


# ---------------------------------------------------------------- the rule, by hand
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
    decision = Decision(action_mask=np.array([True, True, True, False]),
                        durations=(1.0, 2.0, 1.0), done_mask=0, started=(), robot_busy=False,
                        clock=0.0, robot_plan=0)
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


# ---------------------------------------------------------------- draws and seeds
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


def robot_assist_episode(model: str, options: dict, seed: int, stochastic: bool) -> tuple:
    """A RobotAssist episode; the robot takes the valid task quickest for the human (the
    fatigued human's own rule, so it plans the human's task often), else WAIT."""
    env = RobotAssistEnv(AIRPLANE, human_model=model, human_options=options,
                         rules=TeamRules(stochastic=stochastic), invalid_action="raise")
    _, info = env.reset(seed=seed)
    finished, rewards = False, []
    while not finished:
        tasks = np.flatnonzero(info["action_mask"][:-1])
        action = min(tasks, key=lambda a: (env.team.expected_time(HUMAN, int(a)), a)) \
            if tasks.size else WAIT
        _, reward, finished, truncated, info = env.step(int(action))
        assert not truncated
        rewards.append(reward)
    return (info["makespan"], info["peak_fatigue"], info["unwanted"], info["conflicts"],
            tuple(env.sequence()), tuple(rewards))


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


def test_deterministic_under_a_seed():
    runs = {seed: robot_assist_episode("adaptive", {"adaptability": 0.5}, seed, True)
            for seed in range(6)}
    assert all(robot_assist_episode("adaptive", {"adaptability": 0.5}, seed, True) == run
               for seed, run in runs.items())
    assert len({run[4] for run in runs.values()}) > 1  # the draws do change the episode


# ---------------------------------------------------------------- conflicts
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


# ---------------------------------------------------------------- options and registration
def test_registered_with_the_fatigued_defaults():
    assert get_human_model("adaptive") is AdaptiveHuman
    human = make_human("adaptive", AIRPLANE)
    assert isinstance(human, FatiguedHuman)
    assert human.adaptability == 0.7
    assert {k: v for k, v in human.options.items() if k != "adaptability"} == \
        FatiguedHuman(AIRPLANE).options
    problem = AIRPLANE.replace(human={"model": "adaptive", "adaptability": 0.2,
                                      "fatigue_rate": 0.04})
    human = make_human(None, problem)
    assert (human.adaptability, human.options["fatigue_rate"]) == (0.2, 0.04)
    assert make_human("adaptive", AIRPLANE, adaptability=1).adaptability == 1.0


@pytest.mark.parametrize(("options", "message"), [
    ({"adaptability": 1.5}, "'adaptability' is a probability in \\[0, 1\\]"),
    ({"adaptability": -0.1}, "'adaptability' must be a finite number >= 0"),
    ({"adaptability": math.inf}, "'adaptability' must be a finite number >= 0"),
    ({"adaptability": True}, "'adaptability' must be a finite number >= 0"),
    ({"adaptability": "often"}, "'adaptability' must be a finite number >= 0"),
    ({"fatigue_limit": 2.0}, "'fatigue_limit' is a fatigue level"),
    ({"adaptivity": 0.5}, "unknown option 'adaptivity'"),
])
def test_options_are_checked(options, message):
    with pytest.raises(ConfigurationError, match=f"human model 'adaptive': .*{message}"):
        make_human("adaptive", AIRPLANE, **options)


# ---------------------------------------------------------------- a randomized population
def test_randomized_adaptability():
    human = make_human("randomized", AIRPLANE, inner="adaptive",
                       adaptability="uniform(0.3,1.0)")
    assert isinstance(human, RandomizedHuman) and human.inner_model is AdaptiveHuman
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
    runs = [robot_assist_episode("randomized", {"inner": "adaptive",
                                                "adaptability": "uniform(0.3,1.0)"}, s, True)
            for s in (3, 3)]
    assert runs[0] == runs[1]
    with pytest.raises(ConfigurationError, match="'adaptability' is a probability"):
        make_human("randomized", AIRPLANE, inner="adaptive", adaptability="uniform(0.5,1.5)")
