"""The human-robot team: dynamics by hand, the team envs' rules, invariants. (PettingZoo's API and
seed tests on them are ``test_env_checkers.py``'s.)"""

from __future__ import annotations

import dataclasses
import itertools
import math
import random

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
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly, human_alone
from hrc_asp.problem.parts import RobotSpec

IDX = AIRPLANE.index_of
WAIT = AIRPLANE.n_tasks


def team(model: str = "fatigued", **rules) -> TeamAssembly:
    t = TeamAssembly(AIRPLANE, make_human(model, AIRPLANE), TeamRules(**rules))
    t.reset(np.random.default_rng(0))
    return t


# ---------------------------------------------------------------- dynamics by hand
def test_human_alone_fatigue_and_times_by_hand():
    # Best wanted sequence 7 1 8 4 5 2 6 3 by the fatigued human (rate 0.02, slowdown 0.5).
    summary = human_alone(AIRPLANE, make_human("fatigued", AIRPLANE), [7, 1, 8, 4, 5, 2, 6, 3])
    human = summary["schedule"][HUMAN]
    # Task 7: rested, 11 t.u.; fatigue after it 1 - exp(-0.02 * 0.7 * 11) = 0.142727.
    assert human[0] == (7, 0.0, 11.0)
    f1 = 1 - math.exp(-0.02 * 0.7 * 11)
    assert f1 == pytest.approx(0.142727, abs=1e-6)
    # Task 1: base 10 + tool change 2 (tool 2 -> 1) = 12, slowed by 1 + 0.5 f1 -> 12.856368.
    assert human[1][2] - human[1][1] == pytest.approx(12 * (1 + 0.5 * f1))
    assert human[1][2] == pytest.approx(23.856368, abs=1e-6)
    assert summary["makespan"] == human[-1][2]
    assert summary["unwanted"]  # the fatigue ends above the limit 0.4
    assert summary["peak_fatigue"] == pytest.approx(0.508695, abs=1e-6)
    # The paper's human never tires: the single-agent optimum, 67 t.u., wanted.
    plain = human_alone(AIRPLANE, make_human("preference", AIRPLANE), [7, 1, 8, 4, 5, 2, 6, 3])
    assert plain["makespan"] == 67.0 and not plain["unwanted"] and plain["peak_fatigue"] == 0


def test_robot_times_tools_and_capabilities():
    t = team("preference")
    # Robot: 1.5 x base time; first pickup is free; task 7 (tool 2) it cannot do.
    assert t.nominal_time(ROBOT, IDX[1]) == 15.0
    assert not t.action_mask(ROBOT)[IDX[7]] and t.action_mask(HUMAN)[IDX[7]]
    t.step({ROBOT: IDX[8], HUMAN: IDX[7]})
    # The human finishes 7 at 11 while the robot (13.5 for task 8) is still busy.
    assert t.clock == 11.0 and t.running[ROBOT].end == 13.5
    assert t.action_mask(ROBOT).tolist() == [False] * 8 + [True]  # busy: only WAIT
    # Human holds tool 2: task 1 (tool 1) costs its change time 2 -> 12.
    assert t.nominal_time(HUMAN, IDX[1]) == 12.0
    t.step({ROBOT: WAIT, HUMAN: IDX[1]})
    assert t.clock == 13.5  # the robot's task 8 ends next
    # Robot holds tool 1 after task 8: task 2 needs no change; correction: none yet.
    t.step({ROBOT: WAIT, HUMAN: WAIT})
    assert t.clock == 23.0 and t.done_mask == (1 << IDX[7]) | (1 << IDX[8]) | (1 << IDX[1])


def test_wait_rules_and_conflicts():
    t = team("preference")
    mask = t.action_mask(ROBOT)
    assert not mask[WAIT], "nothing in progress: an agent that can start a task must start one"
    with pytest.raises(InvalidActionError, match="robot: WAIT is not allowed"):
        t.step({ROBOT: WAIT, HUMAN: IDX[8]})
    t.step({ROBOT: IDX[1], HUMAN: IDX[1]})  # both pick task 1: the human gets it
    assert t.conflicts == 1 and [w.agent for w in t.works] == [HUMAN]
    with pytest.raises(InvalidActionError, match="robot: task 1 is in progress"):
        t.step({ROBOT: IDX[1], HUMAN: WAIT})  # it decides again at once (not on task 1)


def test_invalid_actions_in_penalize_mode():
    env = hrc_assembly_v0.parallel_env(human_model="preference")
    env.reset(seed=0)
    _, rewards, *_ = env.step({ROBOT: WAIT, HUMAN: WAIT})  # both may not wait: nothing runs
    assert rewards == {ROBOT: -1.0, HUMAN: -1.0}
    assert env.team.clock == 0.0 and not env.team.works
    _, rewards, *_ = env.step({ROBOT: IDX[7], HUMAN: IDX[8]})  # the robot cannot do 7
    assert rewards == {ROBOT: -1.0, HUMAN: 0.0} and env.team.invalid_actions[ROBOT] == 2
    with pytest.raises(InvalidActionError, match="outside"):
        env.step({ROBOT: 99, HUMAN: WAIT})
    strict = hrc_assembly_v0.parallel_env(invalid_action="raise")
    strict.reset(seed=0)
    with pytest.raises(InvalidActionError, match="robot: cannot do task 7"):
        strict.step({ROBOT: IDX[7], HUMAN: IDX[8]})


def test_team_reward_final_info_and_render():
    env = hrc_assembly_v0.parallel_env(render_mode="ansi", invalid_action="raise")
    observations, _ = env.reset(seed=0)
    assert observations[HUMAN]["observation"].shape == env.observation_space(HUMAN)[
        "observation"].shape
    rng = np.random.default_rng(0)
    while env.agents:
        actions = {a: int(rng.choice(np.flatnonzero(observations[a]["action_mask"])))
                   for a in env.agents}
        observations, rewards, terms, _, infos = env.step(actions)
    assert terms == {ROBOT: True, HUMAN: True} and rewards[ROBOT] == rewards[HUMAN]
    info = infos[ROBOT]
    assert set(info) >= {"makespan", "peak_fatigue", "unwanted", "finished", "conflicts"}
    ends = [end for rows in env.schedule().values() for _, _, end in rows]
    assert info["makespan"] == max(ends)
    text = env.render()
    assert "robot |" in text and "human |" in text and "8/8 tasks finished" in text
    picture = hrc_assembly_v0.parallel_env(render_mode="rgb_array")
    picture.reset(seed=0)
    image = picture.render()
    assert image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.uint8


def test_observation_identity_and_mask_agree_with_the_team():
    env = hrc_assembly_v0.parallel_env()
    observations, _ = env.reset(seed=0)
    for agent in env.agents:
        obs = observations[agent]
        assert obs["action_mask"].astype(bool).tolist() == env.team.action_mask(agent).tolist()
    n, tools = AIRPLANE.n_tasks, AIRPLANE.n_tools
    identity = 2 * n + 2 * (tools + 1) + 1
    assert observations[HUMAN]["observation"][identity] == 1.0
    assert observations[ROBOT]["observation"][identity] == 0.0


def test_human_model_instances_are_copied_and_checked(tiny_problem):
    human = make_human("fatigued", AIRPLANE)
    a = hrc_assembly_v0.parallel_env(human_model=human, invalid_action="raise")
    b = hrc_assembly_v0.parallel_env(human_model=human, invalid_action="raise")
    a.reset(seed=0)
    b.reset(seed=0)
    a.step({ROBOT: IDX[1], HUMAN: IDX[7]})
    assert a.human.fatigue > 0 and b.human.fatigue == 0 and human.fatigue == 0
    with pytest.raises(ConfigurationError, match="another problem"):
        hrc_assembly_v0.parallel_env(problem=tiny_problem, human_model=human)


def test_state_matches_its_space():
    from pettingzoo.test import state_test

    state_test(hrc_assembly_v0.env(), hrc_assembly_v0.parallel_env())


def test_robot_assist_only_asks_real_choices():
    env = RobotAssistEnv(invalid_action="raise")
    _, info = env.reset(seed=1)
    rng = np.random.default_rng(1)
    done = False
    while not done:
        mask = info["action_mask"]
        assert mask[:-1].any(), "the robot is only asked when it can start a task"
        assert np.array_equal(mask, env.action_masks())
        _, _, terminated, truncated, info = env.step(int(rng.choice(np.flatnonzero(mask))))
        done = terminated or truncated
    assert terminated and info["finished"]


# ---------------------------------------------------------------- invariants (hypothesis)
def _team_problem(n, seed, factor, change, loads_seed, cannot):
    problem = hrc_asp.generate(n, seed)
    rng = random.Random(loads_seed)
    tasks = tuple(dataclasses.replace(t, ergonomic_load=round(rng.random(), 3))
                  for t in problem.tasks)
    cannot_do = tuple(t.id for t in problem.tasks[:cannot])
    return problem.replace(tasks=tasks, robot=RobotSpec(factor, change, cannot_do))


team_problems = st.builds(_team_problem, st.integers(1, 9), st.integers(0, 10_000),
                          st.floats(1.0, 3.0), st.one_of(st.none(), st.floats(0.0, 4.0)),
                          st.integers(0, 100), st.integers(0, 3))


@settings(max_examples=60, deadline=None)
@given(team_problems, st.integers(0, 2**31 - 1), st.booleans(),
       st.sampled_from(["preference", "fatigued"]), st.sampled_from(["redecide", "wait"]))
def test_team_invariants_on_random_problems(problem, seed, stochastic, model, rule):
    env = hrc_assembly_v0.parallel_env(problem=problem, human_model=model,
                                       rules=TeamRules(stochastic=stochastic, conflict_rule=rule),
                                       invalid_action="raise")
    observations, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    clock, steps = 0.0, 0
    while env.agents:
        actions = {a: int(rng.choice(np.flatnonzero(observations[a]["action_mask"])))
                   for a in env.agents}
        observations, _, terms, truncs, infos = env.step(actions)
        steps += 1
        assert env.team.clock >= clock, "the clock never runs backwards"
        clock = env.team.clock
    n = problem.n_tasks
    # Every valid step ends with a completion, but for a pick the robot lost and decides
    # again (the clock stays put): at most N steps plus those conflicts.
    conflicts = env.team.conflicts if rule == "redecide" else 0
    assert steps <= n + conflicts and all(terms.values()) and not any(truncs.values())
    info = infos[ROBOT]
    works = env.team.works
    # Every task exactly once, by one agent; the robot only does what it can.
    assert sorted(w.action for w in works) == list(range(n))
    assert all(problem.robot_can_do[w.action] for w in works if w.agent == ROBOT)
    end_of = {w.action: w.end for w in works}
    for w in works:
        # Precedence: a task starts after every task it waits for has ended.
        for k in range(n):
            if problem.prerequisite_masks[w.action] >> k & 1:
                assert w.start >= end_of[k] - 1e-9
        assert w.end > w.start
    for agent in (ROBOT, HUMAN):
        mine = sorted((w.start, w.end) for w in works if w.agent == agent)
        assert all(a[1] <= b[0] + 1e-9 for a, b in itertools.pairwise(mine)), \
            "an agent does one task at a time"
    assert info["makespan"] == pytest.approx(max(end_of.values()))
    assert 0.0 <= info["peak_fatigue"] < 1.0


def test_team_state_cache_stays_within_its_bound(monkeypatch):
    monkeypatch.setattr(hrc_asp.mdp.cache, "STATE_CACHE_SIZE", 50)
    problem = hrc_asp.generate(40, seed=3)
    env = hrc_assembly_v0.parallel_env(problem=problem, human_model="preference")
    rng = np.random.default_rng(0)
    seen = set()
    for episode in range(10):
        observations, _ = env.reset(seed=episode)
        while env.agents:
            seen.add(env.team.done_mask)
            actions = {a: int(rng.choice(np.flatnonzero(observations[a]["action_mask"])))
                       for a in env.agents}
            observations, *_ = env.step(actions)
            assert len(env.team._open) <= 50
    assert len(seen) > 150 and env.team._open  # many more states than the bound, still cached


def test_the_team_envs_share_a_normalizer_by_assignment():
    """The eq. 16 normalizer is the team's own; assigning one shares its history."""
    shared = hrc_asp.RewardNormalizer()
    envs = [hrc_assembly_v0.parallel_env(invalid_action="raise"),
            RobotAssistEnv(invalid_action="raise")]
    for env in envs:
        assert env.normalizer is env.team.normalizer is not shared
        env.normalizer = shared
        assert env.team.normalizer is shared
    rng = np.random.default_rng(0)
    for env in envs:
        if isinstance(env, RobotAssistEnv):
            _, info = env.reset(seed=0)
            done = False
            while not done:
                *_, terminated, truncated, info = env.step(
                    int(rng.choice(np.flatnonzero(info["action_mask"]))))
                done = terminated or truncated
        else:
            env.reset(seed=0)
            while env.agents:
                env.step({a: int(rng.choice(np.flatnonzero(env.action_mask(a))))
                          for a in env.agents})
    assert shared.episodes == 2
    with pytest.raises(ValueError, match="normalizer must be a RewardNormalizer"):
        envs[0].normalizer = None
