"""One trial seed, independent random streams: the environment's, the learner's, SB3's.

Gymnasium's ``np_random`` for ``reset(seed=s)`` is the generator ``numpy.random.default_rng(s)``
gives, so a learner seeded with the trial seed itself would draw the environment's numbers.
These tests record the seed of every seeded reset and the initial state of every generator a
learner creates, and check that no two of them coincide (that the same seed still repeats is
``test_learners.py``'s and ``test_team_learners.py``'s).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest
import torch as th
from gymnasium.utils.seeding import np_random

from hrc_asp.envs import AssemblySequenceEnv
from hrc_asp.envs.hrc_assembly_v0 import parallel_env
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.policies import get_learner
from hrc_asp.policies.team import robot_policy
from hrc_asp.policies.team.ppo import PairPPO, RobotPPO

th.set_num_threads(1)

#: Short, cheap settings per trainer (the seeding is what is tested, not the learning).
SHORT: dict[str, dict[str, Any]] = {
    "qlearning": {},
    "random": {},
    "dqn": {"learning_starts": 20, "net_arch": [8]},
    "a2c": {"net_arch": [8]},
    "ppo": {"n_steps": 32, "batch_size": 32, "n_epochs": 1, "net_arch": [8]},
    # unmasked: up to 80 steps an episode; random warm-up actions only (from its generator)
    "rainbow": {"learning_starts": 5000, "net_arch": [8], "head_arch": [8]},
    "rainbow-masked": {"learning_starts": 32, "batch_size": 8, "net_arch": [8],
                       "head_arch": [8]},
}
TINY_PPO = {"n_steps": 8, "batch_size": 8, "n_epochs": 1, "net_arch": [8]}


class RecordingEnv(AssemblySequenceEnv):
    """The assembly environment, noting the seed of every seeded reset."""

    def __init__(self, seeds: list[int], **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.seeds = seeds

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self.seeds.append(seed)
        return super().reset(seed=seed, options=options)


@pytest.fixture
def generators(monkeypatch):
    """Copies (at creation) of every generator made with ``numpy.random.default_rng``."""
    made: list[np.random.Generator] = []
    original = np.random.default_rng

    def recording(*args: Any, **kwargs: Any) -> np.random.Generator:
        generator = original(*args, **kwargs)
        made.append(copy.deepcopy(generator))
        return generator

    monkeypatch.setattr(np.random, "default_rng", recording)
    return made


def first_words(generator: np.random.Generator, n: int = 4) -> list[int]:
    """The first ``n`` 64-bit words of a copy of ``generator``."""
    return copy.deepcopy(generator).bit_generator.random_raw(n).tolist()


def env_words(seed: int) -> list[int]:
    """The first words of Gymnasium's ``np_random`` after ``reset(seed=seed)``."""
    return first_words(np_random(seed)[0])


def train(name: str, seed: int, episodes: int = 30, stochastic: bool = True):
    learner = get_learner(name)
    seeds: list[int] = []
    result = learner(lambda: RecordingEnv(seeds, stochastic=stochastic,
                                          invalid_action=learner.invalid_action),
                     seed, **SHORT[name]).learn(episodes)
    assert len(seeds) == 1, seeds  # one seeded reset; later ones continue the stream
    return result, seeds[0]


@pytest.mark.parametrize("name", ["qlearning", "random", "rainbow", "rainbow-masked"])
def test_the_learners_generator_is_not_the_environments(name, generators):
    _, env_seed = train(name, 3)
    assert generators, "the learner draws from a generator of its own"
    env = env_words(env_seed)
    for generator in generators:
        assert first_words(generator) != env, f"{name} draws the environment's numbers"


@pytest.mark.parametrize("name", ["dqn", "a2c", "ppo", "rainbow", "rainbow-masked"])
def test_sb3_seed_is_not_the_environments_reset_seed(name, generators):
    result, env_seed = train(name, 3)
    model = result.policy.model
    # SB3 seeds torch, NumPy and the action space with model.seed (the action space's generator
    # is Gymnasium's np_random of that seed): it must not be the environment's stream.
    assert model.seed != env_seed
    assert env_words(model.seed) != env_words(env_seed)
    for generator in generators:  # Rainbow's own generator: neither the env's nor SB3's
        assert first_words(generator) not in (env_words(env_seed), env_words(model.seed))


@pytest.mark.parametrize("name", ["qlearning", "random", "rainbow"])
def test_different_trial_seeds_share_no_stream(name, generators):
    _, env3 = train(name, 3)
    learner3 = [first_words(g) for g in generators]
    generators.clear()
    _, env4 = train(name, 4)
    learner4 = [first_words(g) for g in generators]
    streams = [env_words(env3), env_words(env4), *learner3, *learner4]
    assert len({tuple(s) for s in streams}) == len(streams)


# ---------------------------------------------------------------- human-robot training
@pytest.fixture
def team_reset_seeds(monkeypatch):
    """The seeds of every seeded reset of a team environment copy."""
    seeds: list[int] = []
    original = parallel_env.reset

    def reset(self, seed=None, options=None):
        if seed is not None:
            seeds.append(seed)
        return original(self, seed=seed, options=options)

    monkeypatch.setattr(parallel_env, "reset", reset)
    return seeds


def test_joint_training_seeds_use_disjoint_env_copies(team_reset_seeds):
    model3 = PairPPO("airplane", seed=3, **TINY_PPO).learn(steps=64).policy.model
    seeds3 = list(team_reset_seeds)
    team_reset_seeds.clear()
    model4 = PairPPO("airplane", seed=4, **TINY_PPO).learn(steps=64).policy.model
    seeds4 = list(team_reset_seeds)
    assert len(set(seeds3)) == len(seeds3) == PairPPO.copies  # one seeded reset per copy
    assert len(set(seeds4)) == PairPPO.copies
    assert not set(seeds3) & set(seeds4), (seeds3, seeds4)
    # and SB3's own seed (torch, NumPy, action space) is none of the copies' seeds
    assert model3.seed not in seeds3 and model4.seed not in seeds4


def test_robot_training_env_seed_is_not_sb3_seed(monkeypatch):
    seeds: list[int] = []
    original = RobotAssistEnv.reset

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            seeds.append(seed)
        return original(self, seed=seed, options=options)

    monkeypatch.setattr(RobotAssistEnv, "reset", reset)
    model = RobotPPO("airplane", seed=2, **TINY_PPO).learn(steps=16).policy.model
    assert len(seeds) == 1 and seeds[0] != model.seed
    assert env_words(seeds[0]) != env_words(model.seed)


def test_random_robot_of_play_does_not_draw_the_environments_stream(airplane):
    robot = robot_policy("random", airplane, seed=5)
    env_words = np.random.default_rng(5).integers(0, 2**63, 4)
    assert not np.array_equal(robot.rng.integers(0, 2**63, 4), env_words)


@pytest.mark.parametrize("seeds", [(-1,), (2**32,), (1.5,), (True,)])
def test_studies_built_in_python_refuse_seeds_out_of_range(seeds):
    from hrc_asp.experiments.paper import StudyConfig
    from hrc_asp.experiments.teams import HRCStudyConfig

    for config in (StudyConfig, HRCStudyConfig):
        with pytest.raises(ValueError, match="seed must be an integer from 0 to 4294967295"):
            config(seeds=seeds)
