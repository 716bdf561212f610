"""The environments meet the RL libraries' conventions: vector envs, replay buffers, the
observation formats with each library, the one mask convention, render modes and the small
rules. (The libraries' checkers on every environment and format are ``test_env_checkers.py``'s.)
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from pettingzoo.test import (
    max_cycles_test,
    render_test,
)
from problems import AIRPLANE

from hrc_asp.envs import ASSEMBLY_SEQUENCE_ID, ROBOT_ASSIST_ID, hrc_assembly_v0
from hrc_asp.envs.assembly_sequence import AssemblySequenceEnv, make_assembly_sequence
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.errors import ConfigurationError, InvalidActionError
from hrc_asp.mdp.team import HUMAN, ROBOT

N = AIRPLANE.n_tasks
GYM_IDS = (ASSEMBLY_SEQUENCE_ID, ROBOT_ASSIST_ID)
SINGLE_INFO = {"action_mask", "finished", "tasks_done", "assembly_time", "deterministic_time",
               "unwanted"}
TEAM_INFO = {"action_mask", "finished", "tasks_done", "makespan", "peak_fatigue", "unwanted",
             "conflicts", "invalid_actions"}
MASK_KEYS = {"dict": ("observation", "action_mask", np.int8),
             "tianshou": ("obs", "mask", np.bool_),
             "rllib": ("observations", "action_mask", np.int8)}


def masked_choice(rng: np.random.Generator, mask: np.ndarray) -> int:
    """A uniform draw among the set entries (fails on an all-False mask, as samplers do)."""
    return int(rng.choice(np.flatnonzero(mask)))


def shapes(info: dict) -> dict:
    """Key -> shape (nested dicts recursively): what a replay buffer needs to stay equal."""
    return {k: shapes(v) if isinstance(v, dict) else np.shape(v) for k, v in info.items()}


def test_pettingzoo_render_and_max_cycles_tests():
    render_test(lambda render_mode=None: hrc_assembly_v0.env(render_mode=render_mode))
    max_cycles_test(hrc_assembly_v0)


# ---------------------------------------------------------------- PettingZoo conventions
def test_problem_is_positional_and_max_cycles_is_the_limit():
    assert hrc_assembly_v0.env("airplane").unwrapped.problem.name == "airplane"
    env = hrc_assembly_v0.parallel_env("airplane", max_cycles=3)
    assert env.max_cycles == 3 < N  # below N: cut off before it can finish
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    steps = 0
    while env.agents:
        actions = {a: masked_choice(rng, env.action_mask(a)) for a in env.agents}
        _, _, terms, truncs, _ = env.step(actions)
        steps += 1
    assert steps == 3 and all(truncs.values()) and not any(terms.values())
    with pytest.raises(ConfigurationError, match="max_cycles"):
        hrc_assembly_v0.parallel_env(max_cycles=0)


def test_spaces_dicts_on_the_parallel_and_aec_envs():
    parallel = hrc_assembly_v0.parallel_env()
    assert set(parallel.observation_spaces) == set(parallel.action_spaces) == {ROBOT, HUMAN}
    assert parallel.observation_spaces[ROBOT] is parallel.observation_space(ROBOT)
    assert parallel.action_spaces[HUMAN] == gym.spaces.Discrete(N + 1)
    aec = hrc_assembly_v0.env()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # PettingZoo calls the dicts deprecated on wrappers
        assert aec.observation_spaces[HUMAN] == parallel.observation_space(HUMAN)
        assert aec.action_spaces[ROBOT] == gym.spaces.Discrete(N + 1)


# ---------------------------------------------------------------- observation formats
@pytest.mark.parametrize("make", [
    lambda: RobotAssistEnv(dict_observation=True),
    lambda: RobotAssistEnv(stochastic=True),
    lambda: hrc_assembly_v0.parallel_env(max_steps=5),
    lambda: hrc_assembly_v0.parallel_env(fatigue_constraint=True),
    lambda: hrc_assembly_v0.env(conflict_rule="wait"),
], ids=["dict_observation", "stochastic", "max_steps", "fatigue_constraint", "conflict_rule"])
def test_the_team_envs_take_their_rules_as_one_value_and_no_older_names(make):
    with pytest.raises(TypeError, match="unexpected keyword argument"):
        make()


def test_the_box_format_is_the_state_as_sb3_encodes_it():
    """One float 0/1 per digit value, the same as SB3's preprocessing of the MultiDiscrete."""
    torch = pytest.importorskip("torch")
    from stable_baselines3.common.preprocessing import preprocess_obs

    for history in (False, True):
        flat = AssemblySequenceEnv(observe_history=history)
        box = make_assembly_sequence(observation_format="box", observe_history=history)
        rllib = make_assembly_sequence(observation_format="rllib", observe_history=history)
        observations = [env.reset(seed=0)[0] for env in (flat, box, rllib)]
        for _ in range(N):
            encoded = preprocess_obs(torch.as_tensor(observations[0][None]),
                                     flat.observation_space).numpy()[0]
            assert encoded.tolist() == observations[1].tolist()
            assert encoded.tolist() == observations[2]["observations"].tolist()
            action = int(np.flatnonzero(flat.action_masks())[-1])
            observations = [env.step(action)[0] for env in (flat, box, rllib)]


def test_supersuit_box_wrappers_take_the_box_single_agent_env():
    supersuit = pytest.importorskip("supersuit")
    env = supersuit.normalize_obs_v0(supersuit.dtype_v0(
        supersuit.flatten_v0(make_assembly_sequence(observation_format="box")), np.float32))
    observation, info = env.reset(seed=0)
    assert observation.shape == (2 * N + AIRPLANE.n_tools + 1,) and info["action_mask"].any()


def test_supersuit_wrappers_take_the_flat_team_env():
    supersuit = pytest.importorskip("supersuit")
    env = hrc_assembly_v0.parallel_env(observation_format="flat")
    env = supersuit.black_death_v3(supersuit.pad_observations_v0(
        supersuit.dtype_v0(supersuit.flatten_v0(env), np.float32)))
    observations, infos = env.reset(seed=0)
    assert observations[ROBOT].shape == (3 * N + 2 * AIRPLANE.n_tools + 7,)
    assert infos[ROBOT]["action_mask"].any()
    env.step({a: masked_choice(np.random.default_rng(0), infos[a]["action_mask"])
              for a in env.agents})


def test_tianshou_masked_dqn_takes_the_tianshou_mask_unmodified():
    torch = pytest.importorskip("torch")
    pytest.importorskip("tianshou")
    from tianshou.algorithm.modelfree.dqn import DiscreteQLearningPolicy
    from tianshou.algorithm.random import MARLRandomDiscreteMaskedOffPolicyAlgorithm
    from tianshou.data import Batch

    env = make_assembly_sequence(observation_format="tianshou")
    observation, _ = env.reset(seed=0)
    policy = DiscreteQLearningPolicy(model=torch.nn.Linear(N + 1, N),
                                     action_space=env.action_space)
    q = policy.compute_q_value(torch.zeros(1, N), observation["mask"][None])
    assert (q[0] > -1e30).tolist() == observation["mask"].tolist()
    random_policy = MARLRandomDiscreteMaskedOffPolicyAlgorithm(env.action_space).policy
    for _ in range(5):  # its sampler indexes with ~mask: only a bool mask works
        act = random_policy(Batch(obs=Batch(mask=observation["mask"][None]), info={})).act
        assert observation["mask"][int(act[0])]


# ---------------------------------------------------------------- fixed-shape infos
def test_infos_have_the_same_keys_and_shapes_every_step():
    for env in (AssemblySequenceEnv(max_steps=N), RobotAssistEnv(max_steps=N)):
        rng = np.random.default_rng(1)
        keys = SINGLE_INFO if isinstance(env, AssemblySequenceEnv) else TEAM_INFO
        seen = []
        for episode in range(4):  # finished and cut-off episodes (unmasked: invalid actions)
            _, info = env.reset(seed=episode)
            seen.append(shapes(info))
            done = False
            while not done:
                action = int(rng.integers(env.action_space.n)) if episode % 2 else \
                    masked_choice(rng, info["action_mask"])
                *_, terminated, truncated, info = env.step(action)
                seen.append(shapes(info))
                done = terminated or truncated
        assert set(seen[0]) == keys and all(s == seen[0] for s in seen)
    env = hrc_assembly_v0.parallel_env(max_cycles=N)
    _, infos = env.reset(seed=0)
    first = shapes(infos[ROBOT])
    assert set(first) == TEAM_INFO and shapes(infos[HUMAN]) == first
    while env.agents:
        _, _, _, _, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
        assert shapes(infos[ROBOT]) == shapes(infos[HUMAN]) == first


def test_ragged_data_through_methods_and_ragged_info():
    ids = [7, 1, 8, 4, 5, 2, 6, 3]
    for ragged in (False, True):
        env = make_assembly_sequence(ragged_info=ragged)
        env.reset(seed=0)
        for tid in ids:
            *_, info = env.step(AIRPLANE.index_of[tid])
        assert env.unwrapped.sequence() == ids and ("sequence" in info) == ragged
        if ragged:
            assert info["sequence"] == ids
        team = hrc_assembly_v0.parallel_env(ragged_info=ragged, invalid_action="raise")
        team.reset(seed=0)
        rng = np.random.default_rng(0)
        while team.agents:
            _, _, _, _, infos = team.step({a: masked_choice(rng, team.action_mask(a))
                                           for a in team.agents})
        schedule, sequence = team.schedule(), team.sequence()
        assert sorted(sequence) == sorted(ids) and set(schedule) == {ROBOT, HUMAN}
        assert max(end for rows in schedule.values() for *_, end in rows) == \
            infos[ROBOT]["makespan"]
        assert ("schedule" in infos[HUMAN]) == ragged
        if ragged:
            assert infos[HUMAN]["schedule"] == schedule and infos[ROBOT]["sequence"] == sequence


def test_tianshou_replay_buffer_stores_infos_over_episodes():
    pytest.importorskip("tianshou")
    from tianshou.data import Batch, ReplayBuffer

    env = AssemblySequenceEnv(max_steps=N)
    buffer = ReplayBuffer(200)
    rng = np.random.default_rng(0)
    ends, infos = [], []
    for episode in range(6):  # even: finished (masked), odd: cut off with one task done
        observation, info = env.reset(seed=episode)
        done = False
        while not done:
            action = masked_choice(rng, info["action_mask"]) if episode % 2 == 0 else 0
            next_obs, reward, terminated, truncated, info = env.step(action)
            buffer.add(Batch(obs=observation, act=action, rew=reward, terminated=terminated,
                             truncated=truncated, obs_next=next_obs, info=info))
            infos.append(info)
            observation, done = next_obs, terminated or truncated
        ends.append((terminated, truncated))
    assert (True, False) in ends and (False, True) in ends
    stored = buffer[np.arange(len(buffer))].info
    assert set(stored.keys()) == SINGLE_INFO
    # What went in comes out (a ragged value would have been broadcast or refused).
    assert np.array_equal(stored.action_mask, np.array([i["action_mask"] for i in infos]))
    assert stored.tasks_done.tolist() == [i["tasks_done"] for i in infos]
    assert stored.assembly_time.tolist() == [i["assembly_time"] for i in infos]


def test_tianshou_collector_on_the_pettingzoo_env():
    pytest.importorskip("tianshou")
    from tianshou.algorithm.multiagent.marl import MultiAgentPolicy
    from tianshou.algorithm.random import MARLRandomDiscreteMaskedOffPolicyAlgorithm
    from tianshou.data import Collector, VectorReplayBuffer
    from tianshou.env import DummyVectorEnv, PettingZooEnv

    def make():
        return PettingZooEnv(hrc_assembly_v0.env())

    np.random.seed(0)  # the random policy's draws
    probe = make()
    policy = MultiAgentPolicy({agent: MARLRandomDiscreteMaskedOffPolicyAlgorithm(
        probe.action_space).policy for agent in probe.agents})
    envs = DummyVectorEnv([make, make])
    collector = Collector(policy, envs, VectorReplayBuffer(2000, 2))
    collector.reset(gym_reset_kwargs={"seed": 0})
    result = collector.collect(n_episode=10)
    assert result.n_collected_episodes >= 10


# ---------------------------------------------------------------- the one mask convention
@pytest.mark.parametrize("env_id", GYM_IDS)
def test_vector_autoreset_with_a_masked_sampler(env_id):
    envs = gym.vector.SyncVectorEnv([lambda: gym.make(env_id) for _ in range(3)])
    _, infos = envs.reset(seed=0)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(60):
        actions = np.array([masked_choice(rng, infos["action_mask"][i]) for i in range(3)])
        _, _, terminated, truncated, infos = envs.step(actions)
        ended += int(np.sum(terminated | truncated))
    assert ended >= 3


def test_the_last_mask_marks_every_action_on_every_env():
    cases = [(AssemblySequenceEnv(), N, "finished"),
             (AssemblySequenceEnv(max_steps=N), N, "cut off"),
             (AssemblySequenceEnv(invalid_action="terminate"), N, "terminated by a bad action"),
             (RobotAssistEnv(), N + 1, "finished"),
             (RobotAssistEnv(max_steps=N), N + 1, "cut off")]
    for env, size, what in cases:
        _, info = env.reset(seed=0)
        done, k = False, 0
        while not done:
            mask = info["action_mask"]
            assert mask.any()
            # "cut off" and "terminate": invalid actions (the first task twice, or WAIT)
            action = masked_choice(np.random.default_rng(k), mask) if what == "finished" \
                else (0 if isinstance(env, AssemblySequenceEnv) else N)
            *_, terminated, truncated, info = env.step(action)
            done, k = terminated or truncated, k + 1
        assert info["action_mask"].tolist() == [True] * size, what
        assert env.action_masks().tolist() == [True] * size, what
    for fmt in ("dict", "tianshou", "rllib"):
        team = hrc_assembly_v0.parallel_env(observation_format=fmt, max_cycles=2)
        team.reset(seed=0)
        while team.agents:
            observations, *_, infos = team.step({ROBOT: N, HUMAN: N})
        for agent in (ROBOT, HUMAN):
            assert infos[agent]["action_mask"].all() and team.action_mask(agent).all()
            assert observations[agent][MASK_KEYS[fmt][1]].all()


# ---------------------------------------------------------------- rendering
@pytest.mark.parametrize("env_id", GYM_IDS)
def test_sb3_make_vec_env_and_rgb_frames_of_one_size(env_id):
    from stable_baselines3.common.env_util import make_vec_env

    envs = make_vec_env(env_id, n_envs=4)  # SB3 asks for render_mode="rgb_array"
    envs.reset()
    frame = envs.render()
    assert frame is not None and frame.dtype == np.uint8 and frame.ndim == 3
    env = gym.make(env_id, render_mode="rgb_array")
    _, info = env.reset(seed=0)
    sizes = {env.render().shape}
    rng = np.random.default_rng(0)
    for _ in range(2):  # two episodes
        done = False
        while not done:
            *_, terminated, truncated, info = env.step(masked_choice(rng, info["action_mask"]))
            sizes.add(env.render().shape)
            done = terminated or truncated
        _, info = env.reset()
    assert len(sizes) == 1 and next(iter(sizes))[2] == 3


def test_ansi_and_human_render_on_every_env(capsys):
    for make in (lambda mode: gym.make(ASSEMBLY_SEQUENCE_ID, render_mode=mode),
                 lambda mode: gym.make(ROBOT_ASSIST_ID, render_mode=mode),
                 lambda mode: hrc_assembly_v0.parallel_env(render_mode=mode)):
        text_env = make("ansi")
        text_env.reset(seed=0)
        text = text_env.render()
        assert isinstance(text, str) and "airplane" in text
        human = make("human")
        capsys.readouterr()
        human.reset(seed=0)
        assert human.render() is None
        assert capsys.readouterr().out.count("airplane") == 2  # at reset, and render()


# ---------------------------------------------------------------- the small items
def test_spec_max_episode_steps_without_a_time_limit_wrapper(tiny_problem):
    for env_id in GYM_IDS:
        env = gym.make(env_id)
        assert env.spec.max_episode_steps == 10 * N
        wrapper = env
        while isinstance(wrapper, gym.Wrapper):
            assert not isinstance(wrapper, gym.wrappers.TimeLimit)
            wrapper = wrapper.env
    assert tiny_problem.n_tasks == 3
    assert gym.make(ASSEMBLY_SEQUENCE_ID, problem=tiny_problem).spec.max_episode_steps == 30
    assert gym.make(ASSEMBLY_SEQUENCE_ID, max_steps=12).spec.max_episode_steps == 12
    assert gym.make(ROBOT_ASSIST_ID, max_steps=12).spec.max_episode_steps == 12


def test_reset_needed_before_the_first_reset():
    for env in (AssemblySequenceEnv(), RobotAssistEnv()):
        # before any check of the action itself
        for call in (lambda e: e.step(0), lambda e: e.step(99), lambda e: e.step(1.0),
                     lambda e: e.action_masks()):
            with pytest.raises(ResetNeeded, match=r"call reset\(\) before"):
                call(env)
    team = hrc_assembly_v0.parallel_env()
    for bad in (99, 1.0):
        with pytest.raises(ResetNeeded, match=r"call reset\(\) before step\(\)"):
            team.step({ROBOT: bad})
    with pytest.raises(ResetNeeded, match=r"call reset\(\) before action_mask\(\)"):
        team.action_mask(ROBOT)
    with pytest.raises(ResetNeeded, match=r"call reset\(\) before step\(\)"):
        team.step({ROBOT: 0})
    with pytest.raises(InvalidActionError):  # still the library's error class too
        team.step({ROBOT: 0})
    team.reset(seed=0)
    with pytest.raises(InvalidActionError, match="unknown agent 'nobody'"):
        team.action_mask("nobody")
    team.step({ROBOT: N, HUMAN: AIRPLANE.index_of[7]})
    cut = hrc_assembly_v0.parallel_env(max_cycles=1)
    cut.reset(seed=0)
    cut.step({ROBOT: N, HUMAN: AIRPLANE.index_of[7]})
    with pytest.raises(InvalidActionError, match="the episode has ended"):
        cut.step({ROBOT: N})


@pytest.mark.parametrize("bad", [1.0, np.float32(2.0), None, "1", np.array([1])])
def test_team_env_refuses_non_integer_actions_naming_the_agent(bad):
    parallel = hrc_assembly_v0.parallel_env()
    parallel.reset(seed=0)
    with pytest.raises(InvalidActionError, match="robot"):
        parallel.step({ROBOT: bad, HUMAN: AIRPLANE.index_of[7]})
    aec = hrc_assembly_v0.env()
    aec.reset(seed=0)
    agent = aec.agent_selection
    with pytest.raises(InvalidActionError, match=agent):
        aec.step(bad)
        aec.step(AIRPLANE.index_of[7])  # the Parallel step runs once both have acted
