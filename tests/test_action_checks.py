"""Malformed actions and options: every environment rejects them the same way, nothing changes."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from problems import AIRPLANE

import hrc_asp
from hrc_asp.envs import ASSEMBLY_SEQUENCE_ID, ROBOT_ASSIST_ID, AssemblySequenceEnv, hrc_assembly_v0
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.errors import InvalidActionError
from hrc_asp.humans import make_human
from hrc_asp.mdp.assembly import AssemblyMDP
from hrc_asp.mdp.reward import RewardNormalizer
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly

IDX = AIRPLANE.index_of
WAIT = AIRPLANE.n_tasks

#: Values that are not action indices, though ``int()`` would turn most of them into one.
NOT_INDICES = [7.9, 0.99, 0.0, "0", "a", None, math.nan, math.inf, [0], (1,), True, False,
               np.float64(1.0), np.float32(2.0), np.bool_(True), np.array([1]), np.array(1.0),
               np.array(True), {"task": 1}, b"1"]
#: Integer indices of every accepted kind, each meaning task 0.
INDICES_OF_0 = [0, np.int64(0), np.int8(0), np.uint16(0), np.array(0), np.array(0, np.int32)]


def ids(values):
    return [repr(v) for v in values]


# ---------------------------------------------------------------- the one rule
@pytest.mark.parametrize("value", NOT_INDICES, ids=ids(NOT_INDICES))
def test_action_index_rejects_what_is_not_an_integer(value):
    from hrc_asp.mdp.checks import action_index

    with pytest.raises(InvalidActionError, match="must be an integer"):
        action_index(value)


@pytest.mark.parametrize("value", [*INDICES_OF_0, -3, 10**30, np.uint64(2**63)],
                         ids=ids([*INDICES_OF_0, -3, 10**30, np.uint64(2**63)]))
def test_action_index_takes_integers_of_any_kind(value):
    from hrc_asp.mdp.checks import action_index

    index = action_index(value)
    assert type(index) is int and index == int(value)


# ---------------------------------------------------------------- single agent
@pytest.mark.parametrize("mode", ["penalize", "terminate", "raise"])
@pytest.mark.parametrize("value", NOT_INDICES, ids=ids(NOT_INDICES))
def test_single_agent_env_rejects_malformed_actions(mode, value):
    env = AssemblySequenceEnv(invalid_action=mode)
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match="must be an integer"):
        env.step(value)
    assert env.mdp.sequence == [] and env._steps == 0
    mdp = AssemblyMDP("airplane")
    with pytest.raises(InvalidActionError, match="must be an integer"):
        mdp.step(value)
    assert mdp.done_mask == 0


@pytest.mark.parametrize("value", INDICES_OF_0, ids=ids(INDICES_OF_0))
def test_single_agent_env_takes_numpy_integers(value):
    env = AssemblySequenceEnv(invalid_action="raise")
    env.reset(seed=0)
    env.step(value)
    assert env.mdp.sequence == [0] and type(env.mdp.sequence[0]) is int


# ---------------------------------------------------------------- team, Parallel and AEC
def started(env) -> list[tuple[str, int]]:
    return [(w.agent, w.action) for w in env.team.works]


@pytest.mark.parametrize("mode", ["penalize", "raise"])
@pytest.mark.parametrize("value", NOT_INDICES, ids=ids(NOT_INDICES))
@pytest.mark.parametrize("agent", [ROBOT, HUMAN])
def test_parallel_env_rejects_malformed_actions(mode, value, agent):
    env = hrc_assembly_v0.parallel_env(human_model="preference", invalid_action=mode)
    env.reset(seed=0)
    other = HUMAN if agent == ROBOT else ROBOT
    actions = {agent: value, other: IDX[8] if other == HUMAN else IDX[1]}
    with pytest.raises(InvalidActionError, match=f"{agent}: action must be an integer"):
        env.step(actions)
    assert started(env) == [] and env.team.clock == 0.0 and env._steps == 0
    assert env.team.invalid_actions == {ROBOT: 0, HUMAN: 0}


def test_parallel_env_rejects_the_reported_coercions():
    env = hrc_assembly_v0.parallel_env(human_model="preference", invalid_action="raise")
    env.reset(seed=0)
    with pytest.raises(InvalidActionError,
                       match=r"robot: action must be an integer in 0\.\.8, got 7\.9"):
        env.step({ROBOT: 7.9, HUMAN: "0"})
    assert started(env) == []
    with pytest.raises(InvalidActionError, match="actions must be a dict"):
        env.step([IDX[1], IDX[8]])


@pytest.mark.parametrize("value", INDICES_OF_0, ids=ids(INDICES_OF_0))
def test_parallel_env_takes_numpy_integers(value):
    env = hrc_assembly_v0.parallel_env(human_model="preference", invalid_action="raise")
    env.reset(seed=0)
    env.step({ROBOT: np.int64(IDX[8]), HUMAN: value})
    assert sorted(started(env)) == [(HUMAN, 0), (ROBOT, IDX[8])]
    assert all(type(w.action) is int for w in env.team.works)


@pytest.mark.parametrize("mode", ["penalize", "raise"])
@pytest.mark.parametrize("value", NOT_INDICES, ids=ids(NOT_INDICES))
@pytest.mark.parametrize("bad_agent", [ROBOT, HUMAN])
def test_aec_env_rejects_malformed_actions(mode, value, bad_agent):
    env = hrc_assembly_v0.env(human_model="preference", invalid_action=mode)
    env.reset(seed=0)
    good = {ROBOT: IDX[1], HUMAN: IDX[8]}
    with pytest.raises(InvalidActionError, match=f"{bad_agent}: action must be an integer"):
        for _ in range(2):  # the team moves once both agents have acted
            agent = env.agent_selection
            env.step(value if agent == bad_agent else good[agent])
    assert started(env.unwrapped) == [] and env.unwrapped.team.clock == 0.0


def test_aec_env_takes_numpy_integers():
    env = hrc_assembly_v0.env(human_model="preference", invalid_action="raise")
    env.reset(seed=0)
    good = {ROBOT: np.int64(IDX[1]), HUMAN: np.array(IDX[8])}
    for _ in range(2):
        env.step(good[env.agent_selection])
    assert sorted(started(env.unwrapped)) == [(HUMAN, IDX[8]), (ROBOT, IDX[1])]


@pytest.mark.parametrize("make", [hrc_assembly_v0.env, hrc_assembly_v0.raw_env])
@pytest.mark.parametrize("bad", [99, -1, 7.5, None])
def test_aec_env_refuses_a_bad_action_when_given_and_goes_on(make, bad):
    """The robot acts first, its action is buffered until the human's: a refused one is not,
    the robot acts again, and the episode goes on as if it had never been given."""
    env = make(human_model="preference")
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match=r"^robot: action .*(Discrete\(9\)|0\.\.8)"):
        env.step(bad)
    assert env.agent_selection == ROBOT
    assert started(env.unwrapped) == [] and env.unwrapped.team.clock == 0.0
    env.step(IDX[1])
    env.step(IDX[8])
    assert sorted(started(env.unwrapped)) == [(HUMAN, IDX[8]), (ROBOT, IDX[1])]
    while env.agents:  # and the episode plays to its end
        _, _, terminated, truncated, info = env.last()
        env.step(None if terminated or truncated
                 else int(np.flatnonzero(info["action_mask"])[0]))
    assert env.unwrapped.team.finished


def test_aec_env_refuses_an_invalid_action_when_given_under_raise():
    env = hrc_assembly_v0.env(human_model="preference", invalid_action="raise")
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match=r"^robot: WAIT is not allowed now"):
        env.step(WAIT)
    env.step(IDX[1])
    env.step(IDX[8])
    assert sorted(started(env.unwrapped)) == [(HUMAN, IDX[8]), (ROBOT, IDX[1])]


@pytest.mark.parametrize("value", NOT_INDICES, ids=ids(NOT_INDICES))
def test_team_dynamics_reject_malformed_actions_even_when_penalizing(value):
    team = TeamAssembly(AIRPLANE, make_human("preference", AIRPLANE))
    team.reset(np.random.default_rng(0))
    with pytest.raises(InvalidActionError, match="robot: action must be an integer"):
        team.step({ROBOT: value, HUMAN: IDX[8]}, penalize=True)
    assert team.works == [] and team.invalid_actions == {ROBOT: 0, HUMAN: 0}


# ---------------------------------------------------------------- RobotAssist
@pytest.mark.parametrize("mode", ["penalize", "raise"])
@pytest.mark.parametrize("value", NOT_INDICES, ids=ids(NOT_INDICES))
def test_robot_assist_rejects_malformed_actions(mode, value):
    env = RobotAssistEnv(human_model="preference", invalid_action=mode)
    env.reset(seed=0)
    before = env.team.clock, started(env)
    with pytest.raises(InvalidActionError, match="robot: action must be an integer"):
        env.step(value)
    assert (env.team.clock, started(env)) == before


def test_robot_assist_rejects_0_99_through_gym_make():
    env = gym.make(ROBOT_ASSIST_ID, human_model="preference")
    env.reset(seed=0)
    with pytest.raises(InvalidActionError,
                       match=r"robot: action must be an integer in 0\.\.8, got 0\.99"):
        env.step(0.99)
    assert env.unwrapped.team.works == []


@pytest.mark.parametrize("value", [np.int64(0), np.uint8(0), np.array(0)], ids=repr)
def test_robot_assist_takes_numpy_integers(value):
    env = RobotAssistEnv(human_model="preference", invalid_action="raise")
    env.reset(seed=0)
    task = int(np.flatnonzero(env.action_masks()[:-1])[0])
    env.step(value + task)
    assert (ROBOT, task) in started(env)


# ---------------------------------------------------------------- numeric options
BAD_PENALTIES = [math.nan, math.inf, -math.inf, "-1", None, True, [1.0]]


@pytest.mark.parametrize("penalty", BAD_PENALTIES, ids=ids(BAD_PENALTIES))
@pytest.mark.parametrize("make", [
    lambda **kw: AssemblySequenceEnv(**kw),
    lambda **kw: gym.make(ASSEMBLY_SEQUENCE_ID, **kw),
    lambda **kw: hrc_assembly_v0.parallel_env(**kw),
    lambda **kw: hrc_assembly_v0.env(**kw),
    lambda **kw: RobotAssistEnv(**kw),
], ids=["AssemblySequenceEnv", "gym.make", "parallel_env", "env", "RobotAssistEnv"])
def test_invalid_penalty_must_be_a_finite_number(make, penalty):
    with pytest.raises(ValueError, match="invalid_penalty must be a finite number"):
        make(invalid_penalty=penalty)


@pytest.mark.parametrize("penalty", [-1, -0.5, np.float32(-2.0), 0])
def test_finite_penalties_are_kept(penalty):
    env = AssemblySequenceEnv(invalid_penalty=penalty)
    assert env.invalid_penalty == float(penalty) and type(env.invalid_penalty) is float
    team = hrc_assembly_v0.parallel_env(invalid_penalty=penalty)
    assert team.invalid_penalty == float(penalty) and type(team.invalid_penalty) is float


ONE_TASK = hrc_asp.generate(1, 0)
BAD_MAX_STEPS = [True, 1.0, 1.5, math.nan, math.inf, -1, 0, "10", None]


@pytest.mark.parametrize("max_steps", [m for m in BAD_MAX_STEPS if m is not None],
                         ids=ids([m for m in BAD_MAX_STEPS if m is not None]))
@pytest.mark.parametrize("make, expected", [
    # The single-agent env needs room for all N tasks; the team envs take any limit >= 1
    # (PettingZoo's max_cycles), which here, with N = 1, is the same bound.
    (lambda **kw: AssemblySequenceEnv(ONE_TASK, **kw),
     r"max_steps must be an integer >= the number of tasks \(1\), got"),
    (lambda max_steps: hrc_assembly_v0.parallel_env(problem=ONE_TASK, max_cycles=max_steps),
     r"max_cycles must be an integer >= 1, got"),
    (lambda **kw: RobotAssistEnv(ONE_TASK, **kw), r"max_steps must be an integer >= 1, got"),
], ids=["AssemblySequenceEnv", "parallel_env", "RobotAssistEnv"])
def test_max_steps_must_be_an_integer_of_at_least_n(make, expected, max_steps):
    with pytest.raises(ValueError, match=expected):
        make(max_steps=max_steps)


@pytest.mark.parametrize("max_cycles", [True, 1.5, 0, -1, "4"])
def test_max_cycles_is_checked_under_its_own_name(max_cycles):
    with pytest.raises(ValueError, match=r"max_cycles must be an integer >= 1, got"):
        hrc_assembly_v0.parallel_env(max_cycles=max_cycles)


def test_max_steps_takes_numpy_integers():
    assert AssemblySequenceEnv(max_steps=np.int64(9)).max_steps == 9
    assert type(hrc_assembly_v0.parallel_env(max_cycles=np.int32(9)).max_cycles) is int
    assert type(RobotAssistEnv(max_steps=np.int32(9)).max_steps) is int


@pytest.mark.parametrize("value", [math.nan, math.inf, -0.1, True, "0.1", None])
def test_std_fraction_must_be_a_finite_number_at_least_0(value):
    with pytest.raises(ValueError, match="std_fraction must be a finite number >= 0"):
        AssemblyMDP("airplane", std_fraction=value)
    with pytest.raises(ValueError, match="std_fraction must be a finite number >= 0"):
        TeamRules(std_fraction=value)


@pytest.mark.parametrize(("option", "value"), [
    ("window", True), ("window", 0), ("window", 2.0), ("n_std", math.nan), ("n_std", -1.0),
    ("n_std", "2"), ("n_std", None), ("n_std", True),
])
def test_normalizer_options_are_checked(option, value):
    with pytest.raises(ValueError, match=f"{option} must be"):
        RewardNormalizer(**{option: value})


def test_every_env_refuses_a_step_after_the_end_the_same_way():
    single = AssemblySequenceEnv(invalid_action="terminate")
    single.reset(seed=0)
    single.step(IDX[5])  # waits for others: the episode ends
    team = hrc_assembly_v0.parallel_env(human_model="preference", max_cycles=AIRPLANE.n_tasks)
    team.reset(seed=0)
    while team.agents:
        team.step({ROBOT: WAIT, HUMAN: WAIT})  # penalized until truncated
    for step in (single.step, lambda a: team.step({ROBOT: a})):
        with pytest.raises(InvalidActionError, match="the episode has ended; call reset"):
            step(0)
