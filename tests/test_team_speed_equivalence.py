"""The team environments' cached, robot-only fast paths against a straightforward reference.

The reference rebuilds every output from a :class:`~hrc_asp.mdp.team.TeamAssembly` driven
beside the environment with the same seed and actions: the observation vector from the
documented layout, each mask from ``is_valid`` action by action (its per-state cache emptied
first), each info from the team's state, and the human's decision from eq. 18
(``problem.task_time``) and the human model. The reference asks the simulated human at every
team step, busy or not; the environments skip it while the human is busy, which must change
nothing for the built-in models (no draw, the same trajectory).
"""

from __future__ import annotations

import copy
import math
from typing import NamedTuple

import numpy as np
import pytest
from problems import AIRPLANE

import hrc_asp
from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.envs.options import human_for
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import AGENTS, HUMAN, ROBOT, TeamAssembly
from hrc_asp.policies.baselines import RandomPolicy
from hrc_asp.policies.team import play_team_episode
from hrc_asp.problem.parts import RobotSpec

_GENERATED = hrc_asp.generate(9, 3, n_tools=3)
GENERATED = _GENERATED.replace(robot=RobotSpec(cannot_do=[_GENERATED.task_ids[2]]))
PROBLEMS = {"airplane": AIRPLANE, "generated": GENERATED}


def reference_vector(team: TeamAssembly, agent: str) -> np.ndarray:
    """The observation vector of the module docstring, written out field by field."""
    problem = team.problem
    n, tools = problem.n_tasks, problem.n_tools
    other = HUMAN if agent == ROBOT else ROBOT
    scale = float(sum(max(h, r) for h, r in zip(problem.base_times, problem.robot_times,
                                                strict=True)))
    finished = [float(team.done_mask >> a & 1) for a in range(n)]
    doing = [0.0] * n
    remaining = 0.0
    if other in team.running:
        doing[team.running[other].action] = 1.0
        remaining = min(1.0, (team.running[other].end - team.clock) / scale)
    own_tool, other_tool = [0.0] * (tools + 1), [0.0] * (tools + 1)
    own_tool[team.tools[agent]] = 1.0
    other_tool[team.tools[other]] = 1.0
    last = [0.0] * (n + 1)
    last[team.works[-1].action + 1 if team.works else 0] = 1.0
    values = (finished + doing + own_tool + other_tool
              + [remaining, 1.0 if agent == HUMAN else 0.0,
                 min(1.0, max(0.0, team.human.fatigue))]
              + last + [min(1.0, team.clock / scale)])
    return np.array(values, dtype=np.float32)


def reference_mask(team: TeamAssembly, agent: str, last: bool) -> np.ndarray:
    n = team.problem.n_tasks
    team._free_masks = {}  # from the state itself, not from the mask caches
    team._forget_masks()
    return np.array([last or team.is_valid(agent, a) for a in range(n + 1)], dtype=bool)


def reference_info(team: TeamAssembly, agent: str, last: bool, ragged: bool,
                   dtype: type) -> dict:
    info = {"action_mask": reference_mask(team, agent, last).astype(dtype),
            "finished": team.finished, "tasks_done": bin(team.done_mask).count("1"),
            "makespan": team.clock, "peak_fatigue": team.peak_fatigue,
            "unwanted": team.unwanted, "conflicts": team.conflicts,
            "invalid_actions": dict(team.invalid_actions)}
    if last and ragged:
        info["schedule"] = team.schedule()
        info["sequence"] = team.problem.ids_of(team.started)
    return info


def assert_same_array(got: np.ndarray, want: np.ndarray) -> None:
    assert type(got) is np.ndarray and got.flags.writeable and got.flags.owndata
    assert got.dtype == want.dtype and got.shape == want.shape
    assert got.tobytes() == want.tobytes()


def assert_same_info(got: dict, want: dict) -> None:
    assert list(got) == list(want)
    assert_same_array(got["action_mask"], want["action_mask"])
    for key in list(want)[1:]:
        assert type(got[key]) is type(want[key]) and got[key] == want[key], key


def assert_reference_decision(team: TeamAssembly) -> None:
    """``team.decision()`` against eq. 18 recomputed for every valid task of the human."""
    problem, decision = team.problem, team.decision()
    mask = reference_mask(team, HUMAN, False)
    assert_same_array(decision.action_mask, mask)
    want = tuple(team.human.duration(a, problem.task_time(
        a, team.done_mask, team.tools[HUMAN], base=problem.base_times[a],
        change=float(problem.tool_change_time))) if mask[a] else math.inf
        for a in range(problem.n_tasks))
    assert decision.durations == want
    assert decision.started == tuple(w.action for w in team.works)
    assert decision.done_mask == team.done_mask and decision.clock == team.clock
    assert decision.robot_busy == (ROBOT in team.running)


def reference_team(problem, case: Case) -> TeamAssembly:
    """The reference dynamics (one for all episodes: eq. 16's normalizer keeps its history)."""
    return TeamAssembly(problem, human_for(problem, case.model, case.human_options),
                        case.rules())


def pick(rng: np.random.Generator, mask: np.ndarray, unmasked: bool) -> int:
    if unmasked and rng.random() < 0.25:
        return int(rng.integers(len(mask)))
    valid = mask.nonzero()[0]
    return int(valid[rng.integers(len(valid))])


class Case(NamedTuple):
    problem: str
    model: str
    stochastic: bool
    invalid_action: str
    observation_format: str
    ragged_info: bool
    conflict_rule: str = "redecide"
    fatigue_constraint: bool = False
    human_options: dict | None = None
    rests: bool = False  # the episodes include rests forced by the fatigue constraint

    def rules(self) -> TeamRules:
        return TeamRules(stochastic=self.stochastic, conflict_rule=self.conflict_rule,
                         fatigue_constraint=self.fatigue_constraint)

    def env_options(self) -> dict:
        return {"human_model": self.model, "human_options": self.human_options,
                "rules": self.rules(), "invalid_action": self.invalid_action,
                "ragged_info": self.ragged_info}


#: A human who tires fast, so that the fatigue constraint forces rests on the airplane.
TIRING = {"fatigue_rate": 0.08}
CASES = [
    Case("airplane", "fatigued", False, "raise", "dict", False),
    Case("airplane", "fatigued", True, "penalize", "flat", True),
    Case("airplane", "preference", True, "raise", "tianshou", False),
    Case("generated", "fatigued", True, "penalize", "rllib", True),
    Case("generated", "preference", False, "raise", "dict", False),
    Case("airplane", "fatigued", False, "raise", "flat", False, "wait"),
    Case("airplane", "fatigued", False, "raise", "dict", False, "redecide", True, TIRING),
    Case("generated", "fatigued", True, "penalize", "flat", True, "wait", True, TIRING),
    Case("airplane", "boltzmann", True, "penalize", "flat", False),
    Case("generated", "boltzmann-fatigued", False, "raise", "dict", False, "redecide", True,
         TIRING),
    Case("airplane", "adaptive", False, "penalize", "flat", False),
    Case("generated", "adaptive", True, "raise", "flat", False, "wait", True,
         {"adaptability": 0.5, **TIRING}),
    Case("airplane", "randomized", True, "raise", "flat", False, "redecide", True,
         {"fatigue_rate": "uniform(0.02, 0.1)", "rest_threshold": "choice(0.1, 0.3)"}, True),
]


def case_id(case: Case) -> str:
    return "-".join(str(v) for v in case[:8]) + ("-options" if case.human_options else "")


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_parallel_env_matches_the_reference(case):
    name, _, _, invalid, fmt, ragged = case[:6]
    problem = PROBLEMS[name]
    env = hrc_assembly_v0.parallel_env(problem, observation_format=fmt,
                                       max_cycles=2 * problem.n_tasks, **case.env_options())
    vector_of = {"dict": "observation", "tianshou": "obs", "rllib": "observations"}.get(fmt)
    mask_of = {"dict": "action_mask", "tianshou": "mask", "rllib": "action_mask"}.get(fmt)
    rng = np.random.default_rng(1)
    team = reference_team(problem, case)
    rests = 0
    for episode in range(25):
        seed = 100 * episode + 7
        observations, infos = env.reset(seed=seed)
        team.reset(np.random.default_rng(seed))
        last, steps = False, 0
        while True:
            for agent in AGENTS:
                observation = observations[agent]
                vector = observation if vector_of is None else observation[vector_of]
                assert_same_array(vector, reference_vector(team, agent))
                want_info = reference_info(team, agent, last, ragged, np.int8)
                assert_same_info(infos[agent], want_info)
                if mask_of is not None:
                    dtype = bool if fmt == "tianshou" else np.int8
                    assert_same_array(observation[mask_of],
                                      reference_mask(team, agent, last).astype(dtype))
                assert_same_array(env.action_mask(agent), reference_mask(team, agent, last))
            assert_same_array(env.state(), np.concatenate(
                [reference_vector(team, agent) for agent in AGENTS]))
            if last:
                rests += team.rests
                assert env.team.rests == team.rests
                break
            assert_reference_decision(team)
            actions = {agent: pick(rng, reference_mask(team, agent, False),
                                   invalid == "penalize") for agent in AGENTS}
            observations, rewards, terms, truncs, infos = env.step(dict(actions))
            reward, finished = team.step(actions, penalize=invalid == "penalize")
            steps += 1
            truncated = not finished and steps >= env.max_cycles
            for agent in AGENTS:
                want = float(reward) + (env.invalid_penalty if agent in team.invalid_agents
                                        else 0.0)
                assert type(rewards[agent]) is float and rewards[agent] == want
                assert terms[agent] is finished and truncs[agent] is truncated
            last = finished or truncated
            assert env.agents == ([] if last else list(AGENTS))
    assert rests > 0 or not case.rests  # the constraint's rests were played too


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_robot_assist_matches_the_reference(case):
    name, _, _, invalid, fmt, ragged = case[:6]
    fmt = "flat" if fmt == "rllib" else fmt
    problem = PROBLEMS[name]
    env = RobotAssistEnv(problem, observation_format=fmt, max_steps=2 * problem.n_tasks,
                         **case.env_options())
    penalty, wait = env.invalid_penalty, problem.n_tasks
    rng = np.random.default_rng(2)

    def team_step(team: TeamAssembly, robot_action: int) -> tuple[float, bool]:
        """One team step, the human's action by its model (asked even while it is busy);
        the robot's reward."""
        human_action = team.human.choose(team.decision(robot_action))
        reward, finished = team.step({ROBOT: robot_action, HUMAN: human_action},
                                     penalize=invalid == "penalize")
        return float(reward) + (penalty if ROBOT in team.invalid_agents else 0.0), finished

    def check(observation, info, team: TeamAssembly, last: bool) -> None:
        vector = observation if fmt == "flat" else observation[
            "observation" if fmt == "dict" else "obs"]
        assert_same_array(vector, reference_vector(team, ROBOT))
        assert_same_info(info, reference_info(team, ROBOT, last, ragged, bool))
        assert_same_array(env.action_masks(), reference_mask(team, ROBOT, last))

    team = reference_team(problem, case)
    rests = 0
    for episode in range(25):
        seed = 100 * episode + 11
        observation, info = env.reset(seed=seed)
        team.reset(np.random.default_rng(seed))
        steps, finished = 0, False
        while not team.task_mask(ROBOT):  # the robot's forced WAITs before its first choice
            assert_reference_decision(team)
            _, finished = team_step(team, wait)
            steps += 1
        check(observation, info, team, False)
        while True:
            action = pick(rng, reference_mask(team, ROBOT, False), invalid == "penalize")
            assert_reference_decision(team)
            want_reward, finished = team_step(team, action)
            steps += 1
            truncated = not finished and steps >= env.max_steps
            while not (finished or truncated) and not team.task_mask(ROBOT):
                assert_reference_decision(team)
                step_reward, finished = team_step(team, wait)
                want_reward += step_reward
                steps += 1
                truncated = not finished and steps >= env.max_steps
            observation, reward, terminated, truncated_got, info = env.step(action)
            assert type(reward) is float and reward == want_reward
            assert terminated is finished and truncated_got is truncated
            check(observation, info, team, finished or truncated)
            if finished or truncated:
                rests += team.rests
                assert env.team.rests == team.rests
                break
    assert rests > 0 or not case.rests  # the constraint's rests were played too


@pytest.mark.parametrize("case", [c for c in CASES if not c.ragged_info], ids=case_id)
def test_play_team_episode_matches_asking_the_human_every_step(case):
    """``play_team_episode`` with the simulated human against a loop asking it at every step."""
    problem = PROBLEMS[case.problem]
    options = {**case.env_options(), "invalid_action": "raise"}
    env = hrc_assembly_v0.parallel_env(problem, **options)
    reference = hrc_assembly_v0.parallel_env(problem, **options)
    for seed in range(8):
        got = play_team_episode(env, RandomPolicy(seed), None, seed)
        robot = RandomPolicy(seed)
        observations, _ = reference.reset(seed=seed)
        team = reference.team
        while reference.agents:
            obs = observations[ROBOT]
            action = robot.act(obs["observation"], obs["action_mask"].astype(bool))
            human = team.human.choose(team.decision(action))
            observations, _, _, _, infos = reference.step({ROBOT: action, HUMAN: human})
        want = {**infos[ROBOT], **team.summary()}
        assert list(got) == list(want)
        for key in want:
            if key == "action_mask":
                assert_same_array(got[key], want[key])
            else:
                assert got[key] == want[key], key


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_cached_masks_match_the_state(case):
    """The per-state mask cache against masks computed from the state, after every change,
    and in copies of the team (as the team optimum's search makes them)."""
    problem = PROBLEMS[case.problem]
    team = reference_team(problem, case)
    rng = np.random.default_rng(3)

    def fresh(t: TeamAssembly, agent: str) -> int:
        """The mask computed anew from ``t``'s state (a copy, its mask caches emptied)."""
        t = copy.copy(t)
        t._free_masks = {}
        t._forget_masks()
        return t.mask_bits(agent)

    for episode in range(10):
        team.reset(np.random.default_rng(episode))
        forks = []
        while not team.finished:
            for t in [team, *forks]:
                for agent in AGENTS:
                    if not t.finished:
                        assert t.mask_bits(agent) == fresh(t, agent)
                        assert t.task_mask(agent) == fresh(t, agent) & ~(1 << t.wait)
            if rng.random() < 0.2:  # a copy of the state, sharing the caches (team_optimum's)
                fork = copy.copy(team)
                for name in ("running", "works", "tools", "setups", "invalid_actions",
                             "fatigue_trace"):
                    setattr(fork, name, copy.copy(getattr(team, name)))
                fork.human = copy.deepcopy(team.human, {id(problem): problem})
                forks.append(fork)
            actions = {agent: pick(rng, team.action_mask(agent), True) for agent in AGENTS}
            team.step(actions, penalize=True)
