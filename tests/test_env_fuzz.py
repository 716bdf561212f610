"""Fuzzing the environments: random problems, random action values of every kind.

Each ``step`` either works or raises :class:`InvalidActionError` -- exactly when the value is
not an action index, is out of range, or (in ``"raise"`` mode) is not allowed now -- and a
rejected step changes nothing. After every step that works, the masks agree with the
precedence rules computed here from the task lists, and episodes end within their step limit.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import hrc_asp
from hrc_asp.envs import ASSEMBLY_SEQUENCE_ID, hrc_assembly_v0
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.errors import InvalidActionError
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import AGENTS, HUMAN, ROBOT
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.parts import RobotSpec

FUZZ = settings(max_examples=120, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def is_index(value: object) -> bool:
    """The documented rule, written out: an integer of Python or NumPy, not a bool."""
    if isinstance(value, bool | np.bool_):
        return False
    if isinstance(value, np.ndarray):
        return value.shape == () and np.issubdtype(value.dtype, np.integer)
    return isinstance(value, int | np.integer)


def junk(n_actions: int) -> st.SearchStrategy:
    """Values an agent should never send, or may send only by mistake: every kind."""
    return st.one_of(
        st.integers(-(2**70), 2**70),
        st.integers(-3, n_actions + 3),
        st.builds(np.int64, st.integers(-3, n_actions + 3)),
        st.builds(np.uint8, st.integers(0, 255)),
        st.builds(np.array, st.integers(-1, n_actions + 1)),
        st.floats(allow_nan=True, allow_infinity=True),
        st.builds(np.float64, st.floats(-1, n_actions + 1)),
        st.just(math.nan),
        st.none(),
        st.text(max_size=3),
        st.lists(st.integers(0, n_actions), max_size=2),
        st.booleans(),
        st.just(np.bool_(True)),
        st.builds(lambda a: np.array([a]), st.integers(0, n_actions)),
    )


def draw_action(data, mask: np.ndarray):
    """Mostly a valid action (as an int or a NumPy integer), else anything from :func:`junk`."""
    valid = np.flatnonzero(mask)
    if valid.size and data.draw(st.integers(0, 3), label="valid?") > 0:
        action = valid[data.draw(st.integers(0, valid.size - 1), label="which")]
        return data.draw(st.sampled_from([int(action), action, np.int8(action)]), label="as")
    return data.draw(junk(len(mask)), label="junk")


def open_tasks(problem: AssemblyProblem, done: set[int]) -> set[int]:
    """Indices of the tasks not done whose ``after`` tasks are all done (from the task list)."""
    ids = problem.task_ids
    return {a for a, task in enumerate(problem.tasks)
            if ids[a] not in done and all(k in done for k in task.after)}


def done_ids(problem: AssemblyProblem, done_mask: int) -> set[int]:
    return {t.id for a, t in enumerate(problem.tasks) if done_mask >> a & 1}


def team_problem(n: int, seed: int, factor: float, cannot: int) -> AssemblyProblem:
    problem = hrc_asp.generate(n, seed)
    cannot_do = tuple(t.id for t in problem.tasks[:min(cannot, n - 1)])
    return problem.replace(robot=RobotSpec(factor, None, cannot_do))


problems = st.builds(hrc_asp.generate, st.integers(1, 8), st.integers(0, 10_000))
team_problems = st.builds(team_problem, st.integers(1, 8), st.integers(0, 10_000),
                          st.floats(1.0, 2.0), st.integers(0, 3))


# ---------------------------------------------------------------- AssemblySequence-v0
@FUZZ
@given(problems, st.sampled_from(["penalize", "terminate", "raise"]), st.booleans(),
       st.booleans(), st.sampled_from(["flat", "box", "dict", "tianshou", "rllib"]),
       st.integers(0, 2**31 - 1), st.data())
def test_assembly_sequence_env_under_fuzzed_actions(problem, mode, stochastic, history,
                                                    observation_format, seed, data):
    n = problem.n_tasks
    max_steps = n + data.draw(st.integers(0, 2 * n), label="extra steps")
    env = gym.make(ASSEMBLY_SEQUENCE_ID, problem=problem, invalid_action=mode,
                   stochastic=stochastic, observe_history=history,
                   observation_format=observation_format, max_steps=max_steps)
    core = env.unwrapped
    _, info = env.reset(seed=seed)
    steps, ended = 0, False
    while not ended:
        before = (core.mdp.done_mask, list(core.mdp.sequence), core._steps)
        action = draw_action(data, info["action_mask"])
        allowed = open_tasks(problem, done_ids(problem, before[0]))
        expect_error = (not is_index(action) or not 0 <= action < n
                        or (mode == "raise" and int(action) not in allowed))
        if expect_error:
            with pytest.raises(InvalidActionError):
                env.step(action)
            event("refused")
            assert (core.mdp.done_mask, core.mdp.sequence, core._steps) == before
            continue
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        assert obs in env.observation_space and math.isfinite(reward)
        done = done_ids(problem, core.mdp.done_mask)
        if int(action) in allowed:
            assert core.mdp.sequence == [*before[1], int(action)]
        else:
            assert core.mdp.sequence == before[1] and reward == -1.0
        mask = info["action_mask"]
        all_done = len(done) == n
        assert terminated == (all_done or (mode == "terminate" and int(action) not in allowed))
        assert truncated == (not terminated and steps == max_steps)
        assert steps <= max_steps
        ended = terminated or truncated
        # Running: the precedence rules; on the last step every action (the mask convention).
        expected = set(range(n)) if ended else open_tasks(problem, done)
        assert set(np.flatnonzero(mask).tolist()) == expected, "mask = precedence rules"
    event("finished" if len(done) == n else "cut off")
    with pytest.raises(InvalidActionError):  # a step after the end
        env.step(draw_action(data, np.zeros(n, dtype=bool)))


# ---------------------------------------------------------------- the team, Parallel
def check_team_masks(env, observations) -> None:
    """Each agent's mask against the rules: idle, open, nobody on it, able; WAIT as documented."""
    team, problem = env.team, env.problem
    n = problem.n_tasks
    done = done_ids(problem, team.done_mask)
    running = {w.action for w in team.running.values()}
    for work in team.running.values():  # a running task had its prerequisites finished
        assert work.action in open_tasks(problem, done)
    for agent in AGENTS:
        mask = observations[agent]["action_mask"].astype(bool)
        if agent in team.running or len(done) == n:
            expected = set()
        else:
            expected = {a for a in open_tasks(problem, done) - running
                        if agent == HUMAN or problem.robot_can_do[a]}
        assert set(np.flatnonzero(mask[:n]).tolist()) == expected
        assert mask[n] == (agent in team.running or bool(team.running) or not expected)


@FUZZ
@given(team_problems, st.sampled_from(["penalize", "raise"]),
       st.sampled_from(["preference", "fatigued"]), st.booleans(), st.integers(0, 2**31 - 1),
       st.data())
def test_team_parallel_env_under_fuzzed_actions(problem, mode, model, stochastic, seed, data):
    n = problem.n_tasks
    max_steps = n + data.draw(st.integers(0, 2 * n), label="extra steps")
    env = hrc_assembly_v0.parallel_env(problem=problem, human_model=model,
                                       rules=TeamRules(stochastic=stochastic),
                                       invalid_action=mode, max_cycles=max_steps)
    observations, _ = env.reset(seed=seed)
    check_team_masks(env, observations)
    steps = 0
    while env.agents:
        team = env.team
        before = (team.clock, len(team.works), dict(team.invalid_actions), env._steps)
        actions = {agent: draw_action(data, observations[agent]["action_mask"])
                   for agent in AGENTS if data.draw(st.integers(0, 9), label="acts?") > 0}
        sent = {agent: actions.get(agent, n) for agent in AGENTS}  # a missing agent waits
        malformed = any(not is_index(a) or not 0 <= a <= n for a in sent.values())
        invalid = not malformed and any(
            not observations[agent]["action_mask"][int(a)] for agent, a in sent.items())
        if malformed or (invalid and mode == "raise"):
            with pytest.raises(InvalidActionError):
                env.step(actions)
            event("refused")
            assert (team.clock, len(team.works), team.invalid_actions, env._steps) == before
            continue
        observations, rewards, terms, truncs, _ = env.step(actions)
        steps += 1
        assert team.clock >= before[0]
        assert all(math.isfinite(r) for r in rewards.values())
        for agent in AGENTS:
            assert observations[agent] in env.observation_space(agent)
        if env.agents:
            check_team_masks(env, observations)
        else:  # the last step marks every action (the mask convention)
            assert all(observations[agent]["action_mask"].all() for agent in AGENTS)
        finished = team.done_mask == problem.full_mask
        assert set(terms.values()) == {finished}
        assert set(truncs.values()) == {not finished and steps == max_steps}
        assert steps <= max_steps and (env.agents == []) == (finished or steps == max_steps)
    event("finished" if env.team.finished else "cut off")
    if not any(env.team.invalid_actions.values()):
        assert steps <= n + env.team.conflicts, \
            "every step with valid actions ends with a completion, but for a lost pick"
    with pytest.raises(InvalidActionError):  # a step after the end
        env.step({ROBOT: draw_action(data, np.ones(n + 1, dtype=bool))})


# ---------------------------------------------------------------- RobotAssist-v0
@FUZZ
@given(team_problems, st.sampled_from(["penalize", "raise"]),
       st.sampled_from(["preference", "fatigued"]), st.booleans(), st.integers(0, 2**31 - 1),
       st.data())
def test_robot_assist_env_under_fuzzed_actions(problem, mode, model, stochastic, seed, data):
    n = problem.n_tasks
    max_steps = n + data.draw(st.integers(0, 2 * n), label="extra steps")
    env = RobotAssistEnv(problem, human_model=model, rules=TeamRules(stochastic=stochastic),
                         invalid_action=mode, max_steps=max_steps)
    try:
        _, info = env.reset(seed=seed)
    except RuntimeError as err:  # documented: the human finished before the robot could choose
        assert "before the robot could start any task" in str(err)
        return
    team = env.team
    ended = False
    while not ended:
        mask = info["action_mask"]
        assert mask[:-1].any(), "every step is a real choice of the robot"
        assert np.array_equal(mask, env.action_masks())
        check_team_masks(env, {ROBOT: {"action_mask": mask},
                                        HUMAN: {"action_mask": team.action_mask(HUMAN)}})
        before = (team.clock, len(team.works), dict(team.invalid_actions), env._steps)
        action = draw_action(data, mask)
        malformed = not is_index(action) or not 0 <= action <= n
        invalid = not malformed and not mask[int(action)]
        if malformed or (invalid and mode == "raise"):
            with pytest.raises(InvalidActionError):
                env.step(action)
            event("refused")
            assert (team.clock, len(team.works), team.invalid_actions,
                    env._steps) == before
            continue
        obs, reward, terminated, truncated, info = env.step(action)
        assert obs in env.observation_space and math.isfinite(reward)
        assert env._steps <= max_steps
        finished = team.done_mask == problem.full_mask
        assert terminated == finished
        assert truncated == (not finished and env._steps == max_steps)
        ended = terminated or truncated
    event("finished" if team.finished else "cut off")
    if not any(team.invalid_actions.values()):
        assert env._steps <= n + team.conflicts, \
            "every step with valid actions ends with a completion, but for a lost pick"
    with pytest.raises(InvalidActionError):  # a step after the end
        env.step(draw_action(data, np.ones(n + 1, dtype=bool)))
