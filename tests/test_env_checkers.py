"""The RL libraries' own checkers on every environment, in every observation format and under
each option that changes the observation or the dynamics: Gymnasium's and Stable-Baselines3's
``check_env`` on the two Gymnasium ids, PettingZoo's API and seed tests on the team
environment's Parallel and AEC forms. Beside them, per environment and format, what the
observation holds, and the seeding contract of the Gymnasium envs.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, seed_test
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from hrc_asp.envs import ASSEMBLY_SEQUENCE_ID, ROBOT_ASSIST_ID, hrc_assembly_v0
from hrc_asp.envs.assembly_sequence import make_assembly_sequence
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.errors import ConfigurationError
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.wrappers import FORMATS

PARALLEL = "hrc_assembly_v0.parallel_env"
AEC = "hrc_assembly_v0.env"
#: Every environment, by the name a user calls it, and what builds it from keyword arguments.
MAKERS: dict[str, Callable[..., Any]] = {
    ASSEMBLY_SEQUENCE_ID: make_assembly_sequence,
    ROBOT_ASSIST_ID: RobotAssistEnv,
    PARALLEL: hrc_assembly_v0.parallel_env,
    AEC: hrc_assembly_v0.env,
}
GYMNASIUM = (ASSEMBLY_SEQUENCE_ID, ROBOT_ASSIST_ID)
#: The options of each environment that change its observation or its dynamics (the default
#: options, ``{}``, are checked in every format).
OPTIONS: dict[str, dict[str, dict[str, Any]]] = {
    ASSEMBLY_SEQUENCE_ID: {
        "-".join(name for name in (mode, "stochastic" * stochastic, "history" * history)
                 if name): {"invalid_action": mode, "stochastic": stochastic,
                            "observe_history": history}
        for mode, stochastic, history in itertools.product(
            ("penalize", "terminate"), (False, True), (False, True))
        if (mode, stochastic, history) != ("penalize", False, False)},
    ROBOT_ASSIST_ID: {"stochastic": {"rules": TeamRules(stochastic=True)}},
    PARALLEL: {"preference": {"human_model": "preference"},
               "stochastic": {"rules": TeamRules(stochastic=True)}},
}
OPTIONS[AEC] = OPTIONS[PARALLEL]
#: Where each Dict format keeps the vector and the mask, and the mask's dtype (as documented).
MASK_KEYS = {"dict": ("observation", "action_mask", np.int8),
             "tianshou": ("obs", "mask", np.bool_),
             "rllib": ("observations", "action_mask", np.int8)}


def cases() -> list[Any]:
    """Every environment in every format with its default options, and each of its option
    variants in the flat format and in the Dict format (the mask beside the vector)."""
    out = [pytest.param(env, fmt, {}, id=f"{env}-{fmt}") for env in MAKERS for fmt in FORMATS]
    out += [pytest.param(env, fmt, options, id=f"{env}-{fmt}-{name}")
            for env in MAKERS for name, options in OPTIONS[env].items()
            for fmt in ("flat", "dict")]
    return out


def without_make_wrappers(env: gym.Env) -> gym.Env:
    """``env`` without the checker and order wrappers ``gymnasium.make`` adds (what remains:
    the environment in the wrappers of its observation format, if any)."""
    while isinstance(env, gym.wrappers.PassiveEnvChecker | gym.wrappers.OrderEnforcing):
        env = env.env
    return env


# ---------------------------------------------------------------- the libraries' checkers
@pytest.mark.parametrize(("env_id", "observation_format", "options"), cases())
def test_the_libraries_checkers_pass(env_id, observation_format, options):
    def make(**more):
        return MAKERS[env_id](observation_format=observation_format, **options, **more)

    with warnings.catch_warnings():
        if env_id in GYMNASIUM:
            warnings.simplefilter("error")  # the checkers' warnings count as failures
            # An environment inside the wrappers of its format: the checker says so, once.
            warnings.filterwarnings("ignore", message=".*is different from the unwrapped version")
            env = gym.make(env_id, observation_format=observation_format,
                           render_mode="rgb_array", **options)
            gym_check_env(without_make_wrappers(env), skip_render_check=False)
            sb3_check_env(make(), warn=True)
            return
        warnings.filterwarnings("ignore", message=".*agents to be named.*")
        warnings.filterwarnings("ignore", message=".*is deprecated.*")
        if env_id == PARALLEL:
            parallel_api_test(make(), num_cycles=300)
            parallel_seed_test(make)
        else:
            api_test(make(), num_cycles=300)
            seed_test(make)


# ---------------------------------------------------------------- what each format observes
@pytest.mark.parametrize("observation_format", list(FORMATS))
@pytest.mark.parametrize("env_id", list(MAKERS))
def test_the_observation_carries_the_mask_of_the_info(env_id, observation_format):
    env = MAKERS[env_id](observation_format=observation_format)
    team = env_id in (PARALLEL, AEC)
    if env_id == AEC:
        env.reset(seed=0)
        agent = env.agent_selection
        observation, *_, info = env.last()
        space = env.observation_space(agent)
    elif team:
        observations, infos = env.reset(seed=0)
        observation, info, space = observations["robot"], infos["robot"], \
            env.observation_space("robot")
    else:
        observation, info = env.reset(seed=0)
        space = env.observation_space
    assert observation in space
    # bool in the Gymnasium envs, int8 (PettingZoo's convention) in the team env
    assert info["action_mask"].dtype == (np.int8 if team else np.bool_)
    assert info["action_mask"].any()
    if observation_format in ("flat", "box"):
        assert isinstance(observation, np.ndarray) and not isinstance(space, gym.spaces.Dict)
        if observation_format == "box":
            assert isinstance(space, gym.spaces.Box) and space.dtype == np.float32
        return
    vector_key, mask_key, dtype = MASK_KEYS[observation_format]
    assert set(observation) == {vector_key, mask_key}
    if observation_format == "rllib":  # RLlib's encoders take a Box only
        assert isinstance(space[vector_key], gym.spaces.Box)
    assert observation[mask_key].dtype == dtype
    assert observation[mask_key].astype(bool).tolist() == info["action_mask"].tolist()


@pytest.mark.parametrize("env_id", list(MAKERS))
def test_an_unknown_observation_format_is_refused(env_id):
    with pytest.raises(ConfigurationError, match="observation_format must be one of"):
        MAKERS[env_id](observation_format="onehot")


# ---------------------------------------------------------------- seeding
#: Stochastic task times: the seed decides them.
STOCHASTIC = {ASSEMBLY_SEQUENCE_ID: ({"stochastic": True}, "assembly_time"),
              ROBOT_ASSIST_ID: ({"rules": TeamRules(stochastic=True)}, "makespan")}


@pytest.mark.parametrize("env_id", GYMNASIUM)
def test_same_seed_same_episodes_another_seed_other_times(env_id):
    """One seeded reset decides the episodes after it (each reset continues the stream)."""
    options, time_key = STOCHASTIC[env_id]

    def episodes(seed):
        env = gym.make(env_id, **options)
        env.reset(seed=seed)
        out = []
        for _ in range(5):
            _, info = env.reset()
            done = False
            while not done:
                action = int(np.flatnonzero(info["action_mask"])[-1])
                _, reward, terminated, truncated, info = env.step(action)
                done = terminated or truncated
            out.append((info[time_key], reward))
        return out

    assert episodes(7) == episodes(7)
    assert episodes(7) != episodes(8)
