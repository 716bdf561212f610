"""The observation formats as wrappers: what each wrapper gives, their composition by
``observation_format``, their re-making from a spec, and the building blocks per agent."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from problems import AIRPLANE

from hrc_asp.envs import ASSEMBLY_SEQUENCE_ID, AssemblySequenceEnv, hrc_assembly_v0
from hrc_asp.errors import ConfigurationError
from hrc_asp.mdp.team import AGENTS
from hrc_asp.wrappers import (
    FORMATS,
    MaskInObservation,
    OneHotObservation,
    RaggedInfo,
    with_observation_format,
)

N = AIRPLANE.n_tasks


def masked_episode(env: gym.Env, seed: int) -> list:
    """One episode with a masked random agent: every observation, as plain lists."""
    rng = np.random.default_rng(seed)
    observation, info = env.reset(seed=seed)
    seen, done = [observation], False
    while not done:
        action = int(rng.choice(np.flatnonzero(info["action_mask"])))
        observation, _, terminated, truncated, info = env.step(action)
        seen.append(observation)
        done = terminated or truncated
    return seen


def plain(observation) -> object:
    if isinstance(observation, dict):
        return {k: (v.dtype.name, v.tolist()) for k, v in observation.items()}
    return observation.dtype.name, observation.tolist()


def test_one_hot_is_one_float_per_digit_value():
    env = OneHotObservation(AssemblySequenceEnv())
    assert env.observation_space == spaces.Box(0.0, 1.0, (2 * N + AIRPLANE.n_tools + 1,),
                                               dtype=np.float32)
    for raw, encoded in zip(masked_episode(AssemblySequenceEnv(), 0), masked_episode(env, 0),
                            strict=True):
        digits = np.split(encoded, np.cumsum([2] * N)[:])  # N pairs, then the tool's values
        assert [int(np.argmax(d)) for d in digits] == raw.tolist()
        assert encoded.sum() == N + 1 and encoded.dtype == np.float32
    with pytest.raises(ConfigurationError, match="MultiDiscrete"):
        OneHotObservation(OneHotObservation(AssemblySequenceEnv()))  # a Box already


def test_mask_in_observation_under_chosen_keys():
    env = MaskInObservation(AssemblySequenceEnv(), "state", "legal", "bool")
    assert env.observation_space == spaces.Dict({
        "state": AssemblySequenceEnv().observation_space,
        "legal": spaces.Box(0, 1, (N,), dtype=np.bool_)})
    observation, info = env.reset(seed=0)
    assert observation["legal"].tolist() == info["action_mask"].tolist()
    assert observation["legal"] is not info["action_mask"]  # a copy: the info keeps its own
    *_, info = env.step(int(np.flatnonzero(info["action_mask"])[0]))
    assert env.observation(np.zeros(N + 1))["legal"].tolist() == info["action_mask"].tolist()
    for bad in ({"mask_dtype": "float32"}, {"mask_space": "discrete"},
                {"mask_space": "multibinary", "mask_dtype": "bool"},
                {"observation_key": "x", "mask_key": "x"}):
        with pytest.raises(ConfigurationError):
            MaskInObservation(AssemblySequenceEnv(), **bad)


@pytest.mark.parametrize("observation_format", list(FORMATS))
def test_the_formats_are_their_wrappers(observation_format):
    """gym.make's observation_format is with_observation_format around the bare env."""
    made = gym.make(ASSEMBLY_SEQUENCE_ID, observation_format=observation_format)
    mask_space = "multibinary" if observation_format == "dict" else "box"
    wrapped = with_observation_format(AssemblySequenceEnv(), observation_format,
                                      mask_space=mask_space)
    assert made.observation_space == wrapped.observation_space
    assert list(map(plain, masked_episode(made, 3))) == list(map(plain, masked_episode(wrapped,
                                                                                       3)))
    form = FORMATS[observation_format]
    kinds = []
    env = wrapped
    while isinstance(env, gym.Wrapper):
        kinds.append(type(env))
        env = env.env
    assert kinds == [MaskInObservation] * (form.keys is not None) + \
        [OneHotObservation] * form.box
    if form.keys is not None:
        assert set(wrapped.observation_space) == {form.keys.observation, form.keys.mask}
        assert wrapped.observation_space[form.keys.mask].dtype == form.keys.dtype


@pytest.mark.parametrize("observation_format", list(FORMATS))
def test_a_spec_remakes_the_same_wrappers(observation_format):
    env = gym.make(ASSEMBLY_SEQUENCE_ID, observation_format=observation_format, max_steps=20)
    again = gym.make(env.spec)
    assert again.observation_space == env.observation_space
    assert again.spec.additional_wrappers == env.spec.additional_wrappers
    assert list(map(plain, masked_episode(again, 1))) == list(map(plain, masked_episode(env, 1)))


def test_ragged_info_and_render_collection_through_make():
    env = gym.make(ASSEMBLY_SEQUENCE_ID, ragged_info=True, observation_format="dict")
    _, info = env.reset(seed=0)
    while True:
        assert "sequence" not in info
        *_, terminated, truncated, info = env.step(
            int(np.flatnonzero(info["action_mask"])[0]))
        if terminated or truncated:
            break
    assert info["sequence"] == env.unwrapped.sequence() and len(info["sequence"]) == N
    with pytest.raises(ConfigurationError, match="no schedule"):
        RaggedInfo(AssemblySequenceEnv(), keys=("schedule",))
    frames = gym.make(ASSEMBLY_SEQUENCE_ID, render_mode="rgb_array_list")
    frames.reset(seed=0)
    assert isinstance(frames, gym.wrappers.RenderCollection) and len(frames.render()) == 1


@pytest.mark.parametrize("observation_format", ["box", "dict", "tianshou", "rllib"])
def test_the_building_blocks_pack_a_parallel_env_per_agent(observation_format):
    """MaskKeys and the one-hot rule applied per agent give the team env's own format."""
    flat = hrc_assembly_v0.parallel_env(observation_format="flat")
    own = hrc_assembly_v0.parallel_env(observation_format=observation_format)
    keys = FORMATS[observation_format].keys
    for agent in AGENTS:  # the team env's vector is a Box: the "box" rule keeps it
        space = flat.observation_space(agent)
        if keys is not None:
            space = keys.space(space, flat.action_space(agent).n)
        assert space == own.observation_space(agent)
    observations, infos = flat.reset(seed=5)
    expected, _ = own.reset(seed=5)
    rng = np.random.default_rng(0)
    while True:
        for agent in AGENTS:
            packed = observations[agent] if keys is None else \
                keys.pack(observations[agent], infos[agent]["action_mask"])
            assert plain(packed) == plain(expected[agent])
        if not flat.agents:
            break
        actions = {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"])))
                   for a in flat.agents}
        observations, _, _, _, infos = flat.step(actions)
        expected, *_ = own.step(actions)
