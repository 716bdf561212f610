"""The team environments' cached, robot-only fast paths against a straightforward reference.

The reference rebuilds every output from a :class:`~hrc_asp.mdp.team.TeamAssembly` driven
beside the environment with the same seed and actions: the observation vector from the
documented layout, each mask from ``is_valid`` action by action, each info from the team's
state, and the human's decision from eq. 18 (``problem.task_time``) and the human model.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import hrc_asp
from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.envs.options import human_for
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.mdp.team import AGENTS, HUMAN, ROBOT, TeamAssembly
from hrc_asp.problem.parts import RobotSpec

AIRPLANE = hrc_asp.load_problem("airplane")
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


def reference_team(problem, model: str, stochastic: bool) -> TeamAssembly:
    """The reference dynamics (one for all episodes: eq. 16's normalizer keeps its history)."""
    return TeamAssembly(problem, human_for(problem, model, None), stochastic=stochastic)


def pick(rng: np.random.Generator, mask: np.ndarray, unmasked: bool) -> int:
    if unmasked and rng.random() < 0.25:
        return int(rng.integers(len(mask)))
    valid = mask.nonzero()[0]
    return int(valid[rng.integers(len(valid))])


CASES = [
    # problem, human model, stochastic, invalid_action, observation_format, ragged_info
    ("airplane", "fatigued", False, "raise", "dict", False),
    ("airplane", "fatigued", True, "penalize", "flat", True),
    ("airplane", "preference", True, "raise", "tianshou", False),
    ("generated", "fatigued", True, "penalize", "rllib", True),
    ("generated", "preference", False, "raise", "dict", False),
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join(map(str, c)))
def test_parallel_env_matches_the_reference(case):
    name, model, stochastic, invalid, fmt, ragged = case
    problem = PROBLEMS[name]
    env = hrc_assembly_v0.parallel_env(problem, human_model=model, stochastic=stochastic,
                                       invalid_action=invalid, observation_format=fmt,
                                       ragged_info=ragged, max_cycles=2 * problem.n_tasks)
    vector_of = {"dict": "observation", "tianshou": "obs", "rllib": "observations"}.get(fmt)
    mask_of = {"dict": "action_mask", "tianshou": "mask", "rllib": "action_mask"}.get(fmt)
    rng = np.random.default_rng(1)
    team = reference_team(problem, model, stochastic)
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


@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join(map(str, c)))
def test_robot_assist_matches_the_reference(case):
    name, model, stochastic, invalid, fmt, ragged = case
    fmt = "flat" if fmt == "rllib" else fmt
    problem = PROBLEMS[name]
    env = RobotAssistEnv(problem, human_model=model, stochastic=stochastic,
                         invalid_action=invalid, observation_format=fmt, ragged_info=ragged,
                         max_steps=2 * problem.n_tasks)
    penalty, wait = env.team_env.invalid_penalty, problem.n_tasks
    rng = np.random.default_rng(2)

    def team_step(team: TeamAssembly, robot_action: int) -> tuple[float, bool]:
        """One team step, the human's action by its model; the robot's reward."""
        human_action = team.human.choose(team.decision())
        reward, finished = team.step({ROBOT: robot_action, HUMAN: human_action},
                                     penalize=invalid == "penalize")
        return float(reward) + (penalty if ROBOT in team.invalid_agents else 0.0), finished

    def check(observation, info, team: TeamAssembly, last: bool) -> None:
        vector = observation if fmt == "flat" else observation[
            "observation" if fmt == "dict" else "obs"]
        assert_same_array(vector, reference_vector(team, ROBOT))
        assert_same_info(info, reference_info(team, ROBOT, last, ragged, bool))
        assert_same_array(env.action_masks(), reference_mask(team, ROBOT, last))

    team = reference_team(problem, model, stochastic)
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
                break
