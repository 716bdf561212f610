"""The team dynamics' options: the conflict rule and the fatigue limit as a hard constraint."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from problems import AIRPLANE

import hrc_asp
from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.errors import ConfigurationError, InvalidActionError
from hrc_asp.humans import make_human
from hrc_asp.humans.fatigue import fatigue_after_rest, fatigue_after_work, slowed_duration
from hrc_asp.mdp.rules import CONFLICT_RULES, TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly
from hrc_asp.problem.parts import RobotSpec

IDX = AIRPLANE.index_of
WAIT = AIRPLANE.n_tasks
RATE, RECOVERY = 0.02, 0.05  # the fatigued human's defaults


def team(model: str = "fatigued", problem=AIRPLANE, human_options=None, **rules):
    t = TeamAssembly(problem, make_human(model, problem, **(human_options or {})),
                     TeamRules(**rules))
    t.reset(np.random.default_rng(0))
    return t


def shortest_first(t: TeamAssembly) -> int:
    """The robot that takes its quickest task, as the simulated human does."""
    tasks = [a for a in range(t.n_tasks) if t.task_mask(ROBOT) >> a & 1]
    return min(tasks, key=lambda a: (t.expected_time(ROBOT, a), a)) if tasks else t.wait


# ---------------------------------------------------------------- the conflict rule
def test_the_loser_of_a_pick_decides_again_at_the_same_instant():
    t = team("preference")
    t.step({ROBOT: IDX[1], HUMAN: IDX[1]})  # both pick task 1: the human gets it
    assert t.conflicts == 1 and t.clock == 0.0 and [w.agent for w in t.works] == [HUMAN]
    mask = t.action_mask(ROBOT)
    assert mask[WAIT] and mask[IDX[8]] and not mask[IDX[1]]  # the human works: WAIT is valid
    t.step({ROBOT: IDX[8], HUMAN: WAIT})  # the human is busy: only WAIT
    assert [(w.agent, w.start) for w in t.works] == [(HUMAN, 0.0), (ROBOT, 0.0)]
    assert t.clock == 10.0  # the human's task 1 (10 t.u.) ends first


def test_under_the_wait_rule_the_loser_waits_for_the_next_completion():
    t = team("preference", conflict_rule="wait")
    t.step({ROBOT: IDX[1], HUMAN: IDX[1]})
    assert t.conflicts == 1 and t.clock == 10.0 and [w.agent for w in t.works] == [HUMAN]
    with pytest.raises(InvalidActionError, match="robot: task 1 is already done"):
        t.step({ROBOT: IDX[1], HUMAN: IDX[2]})


def test_a_robot_with_the_humans_rule_is_no_longer_left_idle():
    """Shortest-task-first beside the fatigued human: under the wait rule the robot loses
    every pick and never works (79.4 t.u.); deciding again, it works beside the human."""
    results = {}
    for rule in CONFLICT_RULES:
        t = team(conflict_rule=rule)
        while not t.finished:
            r = shortest_first(t)
            t.step({ROBOT: r, HUMAN: t.human.choose(t.decision(r))})
        results[rule] = t
    old, new = results["wait"], results["redecide"]
    assert not old.schedule()[ROBOT] and old.conflicts == 7
    assert old.clock == pytest.approx(79.40573911852002)
    assert len(new.schedule()[ROBOT]) == 4 and new.conflicts == 1 and new.clock == 54.0


def test_a_conflict_the_robot_cannot_redecide_advances_the_clock():
    """The human takes the robot's only task: nothing is left to decide, the clock moves on."""
    only_one = AIRPLANE.replace(robot=RobotSpec(cannot_do=(2, 3, 4, 5, 6, 7, 8)))
    t = team("preference", problem=only_one)
    t.step({ROBOT: IDX[1], HUMAN: IDX[1]})
    assert t.conflicts == 1 and t.clock == 10.0


@pytest.mark.parametrize("bad", ["human-first", None, 1])
def test_an_unknown_conflict_rule_is_refused(bad):
    with pytest.raises(ConfigurationError, match="conflict_rule must be one of redecide, wait"):
        team(conflict_rule=bad)
    with pytest.raises(ConfigurationError, match="rules must be a TeamRules"):
        hrc_assembly_v0.parallel_env(rules={"conflict_rule": bad})


def test_fatigue_constraint_must_be_a_flag():
    with pytest.raises(ConfigurationError, match="fatigue_constraint must be true or false"):
        team(fatigue_constraint="yes")


# ---------------------------------------------------------------- the fatigue constraint
def test_the_mask_drops_the_tasks_that_would_end_over_the_limit():
    """After task 8 (9 t.u., load 0.4) the human is at F = 1 - exp(-0.02 * 0.4 * 9); task 1
    (10 t.u., load 0.5, slowed by 1 + 0.5 F) would end at 0.161: over a limit of 0.15, though
    a rested human would end it at 0.095."""
    t = team(human_options={"fatigue_limit": 0.15}, fatigue_constraint=True)
    t.step({ROBOT: IDX[1], HUMAN: IDX[8]})  # the robot takes 1 (15 t.u.), the human 8 (9)
    fatigue = 1 - math.exp(-RATE * 0.4 * 9)
    assert t.clock == 9.0 and t.human.fatigue == pytest.approx(fatigue)
    plain = team(human_options={"fatigue_limit": 0.15})
    plain.step({ROBOT: IDX[1], HUMAN: IDX[8]})
    assert plain.task_mask(HUMAN) == 1 << IDX[7]  # task 1 is the robot's: only 7 is open
    # Task 7 (11 t.u. + 2 for the tool change, load 0.7) would end at 0.22 from here and at
    # 0.166 from a rested start: beyond the limit either way, so resting cannot help: allowed.
    end_7 = fatigue_after_work(fatigue, 0.7, RATE, slowed_duration(13.0, fatigue, 0.5))
    assert end_7 > 0.15 and fatigue_after_work(0.0, 0.7, RATE, 13.0) > 0.15
    assert t.task_mask(HUMAN) == 1 << IDX[7]
    # With the limit at 0.2 the rested human would end task 7 within it (0.166): masked now.
    t2 = team(human_options={"fatigue_limit": 0.2}, fatigue_constraint=True)
    t2.step({ROBOT: IDX[1], HUMAN: IDX[8]})
    assert end_7 > 0.2 and t2.task_mask(HUMAN) == 0
    assert t2.action_mask(HUMAN).tolist() == [False] * 8 + [True]  # the human waits (rests)
    t2.step({ROBOT: WAIT, HUMAN: WAIT})
    assert t2.clock == 15.0 and t2.human.fatigue == pytest.approx(
        fatigue_after_rest(fatigue, RECOVERY, 6.0))


def test_a_human_held_back_alone_rests_the_shortest_time_needed():
    """Nothing else can run (the robot can do nothing): after task 7 (F = 0.1427) both open
    tasks would end above 0.2, so the team rests until task 8 (11 t.u. with the tool change,
    load 0.4) fits; with slowdown 0 the rest has a closed form."""
    idle_robot = AIRPLANE.replace(robot=RobotSpec(cannot_do=AIRPLANE.task_ids))
    options = {"fatigue_limit": 0.2, "slowdown": 0.0}
    t = team(problem=idle_robot, human_options=options, fatigue_constraint=True)
    t.step({ROBOT: WAIT, HUMAN: IDX[7]})
    fatigue = 1 - math.exp(-RATE * 0.7 * 11)
    assert t.clock == 11.0 and t.human.fatigue == pytest.approx(fatigue)
    assert t.task_mask(HUMAN) == 0 and t.action_mask(HUMAN)[WAIT]
    t.step({ROBOT: WAIT, HUMAN: WAIT})
    # 1 - (1 - F') exp(-0.02 * 0.4 * 11) = 0.2  =>  F' = 1 - 0.8 exp(0.088)
    target = 1 - 0.8 * math.exp(RATE * 0.4 * 11)
    rest = math.log(fatigue / target) / RECOVERY
    assert t.rests == 1 and t.clock == pytest.approx(11.0 + rest, rel=1e-8)
    assert t.fatigue_trace[-1] == (t.clock, t.human.fatigue)
    assert t.task_mask(HUMAN) == 1 << IDX[8]  # task 1 (12 t.u.) still needs a longer rest
    t.step({ROBOT: WAIT, HUMAN: IDX[8]})
    assert t.peak_fatigue == pytest.approx(0.2, abs=1e-9) and t.peak_fatigue < 0.2


def test_the_rest_is_minimal_with_slowdown():
    """With slowdown the rest is found by bisection: the end fatigue meets the limit."""
    idle_robot = AIRPLANE.replace(robot=RobotSpec(cannot_do=AIRPLANE.task_ids))
    t = team(problem=idle_robot, human_options={"fatigue_limit": 0.2}, fatigue_constraint=True)
    t.step({ROBOT: WAIT, HUMAN: IDX[7]})
    before = t.human.fatigue
    t.step({ROBOT: WAIT, HUMAN: WAIT})
    rest = t.clock - 11.0
    task = IDX[8]
    nominal = t.nominal_time(HUMAN, task)

    def end(r: float) -> float:
        f = fatigue_after_rest(before, RECOVERY, r)
        return fatigue_after_work(f, 0.4, RATE, slowed_duration(nominal, f, 0.5))

    assert end(rest) <= 0.2 < end(rest * (1 - 1e-6))


def test_penalty_and_constraint_on_the_default_human():
    """The fatigued human beside an idle robot: as a verdict the limit makes the assembly
    unwanted; as a constraint the human rests and stays within it."""
    idle_robot = AIRPLANE.replace(robot=RobotSpec(cannot_do=AIRPLANE.task_ids))
    results = {}
    for constraint in (False, True):
        t = team(problem=idle_robot, fatigue_constraint=constraint)
        while not t.finished:
            t.step({ROBOT: WAIT, HUMAN: t.human.choose(t.decision())})
        results[constraint] = t
    verdict, constrained = results[False], results[True]
    assert verdict.unwanted and verdict.peak_fatigue > 0.4 and verdict.rests == 0
    assert not constrained.unwanted and constrained.peak_fatigue <= 0.4
    assert constrained.rests >= 1 and constrained.clock > verdict.clock


def test_a_human_who_never_tires_is_not_constrained():
    t = team("preference", fatigue_constraint=True)
    assert t.task_mask(HUMAN) == team("preference").task_mask(HUMAN)


def test_the_environments_take_both_options():
    rules = TeamRules(fatigue_constraint=True, conflict_rule="wait")
    env = hrc_assembly_v0.parallel_env(human_options={"fatigue_limit": 0.2}, rules=rules)
    env.reset(seed=0)
    assert env.rules is env.team.rules is rules
    assert env.team.rules.fatigue_constraint and env.team.rules.conflict_rule == "wait"
    robot_env = RobotAssistEnv(rules=TeamRules(fatigue_constraint=True))
    robot_env.reset(seed=0)
    assert robot_env.team.rules.fatigue_constraint
    assert robot_env.team.rules.conflict_rule == "redecide"


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 8), seed=st.integers(0, 10_000), limit=st.floats(0.05, 0.5),
       rule=st.sampled_from(CONFLICT_RULES), stochastic=st.booleans())
def test_random_play_under_the_constraint(n, seed, limit, rule, stochastic):
    """Any valid play finishes; with deterministic times the peak fatigue passes the limit
    only where a task beyond it even from a rested start was started."""
    problem = hrc_asp.generate(n, seed)
    loads = np.random.default_rng(seed).uniform(0.2, 1.0, n)
    problem = problem.replace(tasks=tuple(
        dataclasses.replace(t, ergonomic_load=float(load))
        for t, load in zip(problem.tasks, loads, strict=True)))
    t = TeamAssembly(problem, make_human("fatigued", problem, fatigue_limit=limit,
                                         fatigue_rate=0.05),
                     TeamRules(stochastic=stochastic, conflict_rule=rule,
                               fatigue_constraint=True))
    t.reset(np.random.default_rng(seed))
    rng = np.random.default_rng(seed)
    exempt_started = False
    steps = 0
    while not t.finished:
        actions = {agent: int(rng.choice(np.flatnonzero(t.action_mask(agent))))
                   for agent in (ROBOT, HUMAN)}
        h = actions[HUMAN]
        if h < t.n_tasks:
            end = t.human.fatigue_after_task(h, t.nominal_time(HUMAN, h), t.human.fatigue)
            rested = t.human.fatigue_after_task(h, t.nominal_time(HUMAN, h), 0.0)
            assert end <= limit or rested >= limit, "the mask allows only tasks within the limit"
            exempt_started |= end > limit
        t.step(actions)
        steps += 1
        assert steps <= 3 * n + t.rests
    if not stochastic and not exempt_started:
        assert t.peak_fatigue <= limit + 1e-12


def test_a_human_who_cannot_recover_is_not_held_back_forever():
    """With no recovery, resting cannot bring a task within the limit: the task is allowed
    (there is no rest to wait for) instead of the team resting without end."""
    idle_robot = AIRPLANE.replace(robot=RobotSpec(cannot_do=AIRPLANE.task_ids))
    t = team(problem=idle_robot, human_options={"fatigue_limit": 0.2, "recovery_rate": 0.0},
             fatigue_constraint=True)
    t.step({ROBOT: WAIT, HUMAN: IDX[7]})
    assert t.task_mask(HUMAN) == (1 << IDX[1]) | (1 << IDX[8])  # over the limit, allowed
    while not t.finished:
        t.step({ROBOT: WAIT, HUMAN: t.human.choose(t.decision())})
    assert t.rests == 0 and t.unwanted and t.peak_fatigue > 0.2


def test_no_rest_is_forced_while_the_robot_could_work():
    """An invalid robot WAIT in penalize mode while nothing runs and the human is held back by
    its fatigue: the clock stays put (the robot could have started a task), no rest."""
    for seed in range(300):  # random valid play until such a state comes up
        t = team(human_options={"fatigue_limit": 0.2, "fatigue_rate": 0.08},
                 fatigue_constraint=True)
        rng = np.random.default_rng(seed)
        while not t.finished and (t.running or t.task_mask(HUMAN) or not t.task_mask(ROBOT)):
            t.step({a: int(rng.choice(np.flatnonzero(t.action_mask(a)))) for a in (ROBOT, HUMAN)})
        if not t.finished:
            break
    assert not t.finished, "no state with the human held back and the robot free was found"
    clock, rests = t.clock, t.rests
    t.step({ROBOT: WAIT, HUMAN: WAIT}, penalize=True)
    assert t.invalid_agents == (ROBOT,) and t.clock == clock and t.rests == rests


def test_after_a_forced_rest_the_task_ends_within_the_limit():
    """The rest leaves a margin: the fatigue, updated at every completion, never ends a hair
    above the limit (a deterministic run under the constraint has no violation; without the
    margin these plays ended at 0.40000000000000013)."""
    for seed in (187, 421, 444):
        t = team(human_options={"fatigue_limit": 0.4}, fatigue_constraint=True)
        rng = np.random.default_rng(seed)
        while not t.finished:
            t.step({a: int(rng.choice(np.flatnonzero(t.action_mask(a)))) for a in (ROBOT, HUMAN)})
        assert t.peak_fatigue <= 0.4, seed
