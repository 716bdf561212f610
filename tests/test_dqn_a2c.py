"""DQN, A2C and PPO with action masks: they learn, never act invalidly, save and load; the
MaskablePPO configuration performs SB3's A2C update; DQN's masks hold everywhere. (What every
learner promises, the same seed giving the same log among it, is in ``test_learners.py``.)"""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from reference import reachable_observations
from sb3_contrib import MaskablePPO
from stable_baselines3 import A2C
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import DummyVecEnv

import hrc_asp
from hrc_asp.envs import AssemblySequenceEnv
from hrc_asp.policies import load_policy, rollout
from hrc_asp.policies.a2c import A2C as A2CLearner
from hrc_asp.policies.a2c import a2c_model_kwargs
from hrc_asp.policies.actor_critic import MaskedActorCriticPolicy
from hrc_asp.policies.dqn import MaskedDQN
from hrc_asp.policies.masking import INVALID_Q, ObservationMask, prerequisite_matrix

ALGORITHMS = ("dqn", "a2c", "ppo")
EPISODES = {"dqn": 1500, "a2c": 1000, "ppo": 1000}
SHORT_RUN = {"ppo": {"n_steps": 512}}  # 2048-step rollouts: too few updates in 1000 episodes
LAST = 200  # episodes whose mean time is compared with random's


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """These networks are tiny: extra PyTorch threads only add overhead (and contention)."""
    threads = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(threads)


def factory():
    return lambda: AssemblySequenceEnv("airplane", invalid_action="raise")


@pytest.fixture(scope="module")
def runs():
    # Each learner's own environment raises on an invalid action: a finished run took none.
    return {name: hrc_asp.train(name, "airplane", episodes=EPISODES[name],
                                **SHORT_RUN.get(name, {})) for name in ALGORITHMS}


def summary(records):
    times = np.array([r.deterministic_time for r in records[-LAST:]])
    return times.mean(), sum(r.unwanted for r in records)


@pytest.mark.parametrize("name", ALGORITHMS)
def test_learns_better_than_random_and_never_acts_invalidly(runs, name):
    result = runs[name]
    assert len(result.records) == EPISODES[name]
    assert all(r.invalid_actions == 0 and r.finished and r.steps == 8 for r in result.records)
    time, unwanted = summary(result.records)
    random_time, random_unwanted = summary(
        hrc_asp.train("random", "airplane", episodes=EPISODES[name]).records)
    margin = 0.5 if name == "dqn" else 1.0  # 1-step DQN learns little here (dqn.toml says why)
    assert time < random_time - margin, (time, random_time)
    assert unwanted < random_unwanted, (unwanted, random_unwanted)


@pytest.mark.parametrize("name", ALGORITHMS)
def test_save_load_rollout_gives_a_feasible_sequence(runs, name, tmp_path):
    policy = runs[name].policy
    loaded = load_policy(policy.save(tmp_path / name))
    assert loaded.algorithm == name
    env = AssemblySequenceEnv("airplane", invalid_action="raise")
    info = rollout(loaded, env, seed=0)
    assert info["finished"] and sorted(info["sequence"]) == list(range(1, 9))
    assert rollout(policy, env, seed=0)["sequence"] == info["sequence"]  # same greedy policy


def test_stochastic_setting_runs():
    result = hrc_asp.train("a2c", "airplane", episodes=300, setting="stochastic")
    assert len(result.records) == 300
    assert any(r.assembly_time != r.deterministic_time for r in result.records)


# ---------------------------------------------------------------- A2C is MaskablePPO's update
def test_configured_maskable_ppo_performs_the_a2c_update():
    """Same weights, same rollout: one update of SB3's A2C and of our MaskablePPO agree."""
    hp = {**A2CLearner.defaults, "n_steps": 24, "ent_coef": 0.01, "gamma": 0.95}
    kwargs = a2c_model_kwargs(hp)
    net = {"net_arch": hp["net_arch"], "activation_fn": th.nn.Tanh, "ortho_init": True}
    env = DummyVecEnv([factory()])
    ppo = MaskablePPO(MaskedActorCriticPolicy, env, seed=0, device="cpu",
                      policy_kwargs={**net, **kwargs.pop("policy_kwargs")}, **kwargs)
    a2c = A2C("MlpPolicy", env, learning_rate=hp["learning_rate"], n_steps=hp["n_steps"],
              gamma=hp["gamma"], gae_lambda=hp["gae_lambda"], ent_coef=hp["ent_coef"],
              vf_coef=hp["vf_coef"], max_grad_norm=hp["max_grad_norm"],
              rms_prop_eps=hp["rms_prop_eps"], normalize_advantage=False, policy_kwargs=net,
              seed=1, device="cpu")
    assert isinstance(a2c.policy.optimizer, th.optim.RMSprop)
    assert ppo.policy.optimizer.defaults == a2c.policy.optimizer.defaults
    a2c.policy.load_state_dict(ppo.policy.state_dict())

    # One rollout of random transitions (random digits and tool, all actions valid).
    rng = np.random.default_rng(0)
    n_steps, n_actions = hp["n_steps"], 8
    obs = np.concatenate([rng.integers(0, 2, (n_steps, 8)), rng.integers(0, 3, (n_steps, 1))],
                         axis=1)
    actions = rng.integers(0, n_actions, n_steps)
    rewards = rng.uniform(-1, 1, n_steps).astype(np.float32)
    starts = rng.random(n_steps) < 0.2
    masks = np.ones((n_steps, n_actions), dtype=bool)
    with th.no_grad():
        values, log_probs, _ = ppo.policy.evaluate_actions(
            th.as_tensor(obs), th.as_tensor(actions), action_masks=th.as_tensor(masks))
    for model in (a2c, ppo):
        model.set_logger(Logger(folder=None, output_formats=[]))
        buffer = model.rollout_buffer
        buffer.reset()
        for t in range(n_steps):
            extra = {"action_masks": masks[t][None]} if model is ppo else {}
            buffer.add(obs[t][None], actions[t].reshape(1, 1), rewards[t][None],
                       starts[t][None], values[t].reshape(1, 1), log_probs[t].reshape(1),
                       **extra)
        buffer.compute_returns_and_advantage(last_values=th.tensor([[0.3]]),
                                             dones=np.array([False]))
    np.testing.assert_array_equal(a2c.rollout_buffer.advantages, ppo.rollout_buffer.advantages)

    initial = {name: param.detach().clone() for name, param in ppo.policy.named_parameters()}
    for model in (a2c, ppo):
        np.random.seed(7)  # the buffers shuffle the batch: the same order for both
        model.train()
    ppo_params = dict(ppo.policy.named_parameters())
    assert ppo_params.keys() == dict(a2c.policy.named_parameters()).keys() == initial.keys()
    for name, param in a2c.policy.named_parameters():
        other = ppo_params[name]
        assert th.allclose(param.grad, other.grad, rtol=1e-5, atol=1e-8), name  # seen: 3e-9
        assert th.allclose(param, other, rtol=0, atol=1e-7), name  # seen: 3e-8
        assert (param - initial[name]).abs().max() > 1e-4, name  # the update moved it


def test_fast_actor_critic_forward_matches_sb3_contrib():
    env = AssemblySequenceEnv("airplane")
    policy = MaskedActorCriticPolicy(env.observation_space, env.action_space, lambda _: 1e-3)
    policy.set_training_mode(False)
    rng = np.random.default_rng(1)
    obs = np.concatenate([rng.integers(0, 2, (200, 8)), rng.integers(0, 3, (200, 1))], axis=1)
    masks = ObservationMask(prerequisite_matrix(env.problem))(th.as_tensor(obs)).numpy()
    masks[~masks.any(axis=1), 0] = True
    obs_t, masks_t = th.as_tensor(obs), th.as_tensor(masks)
    with th.no_grad():
        actions, values, log_prob = policy(obs_t, action_masks=masks)
        ref_values, ref_log_prob, _ = policy.evaluate_actions(obs_t, actions,
                                                              action_masks=masks_t)
        greedy, *_ = policy(obs_t, deterministic=True, action_masks=masks)
        ref_greedy = policy.get_distribution(obs_t, masks).get_actions(deterministic=True)
    assert masks[np.arange(200), actions.numpy()].all()
    assert th.allclose(values, ref_values, atol=1e-5)
    assert th.allclose(log_prob, ref_log_prob, atol=1e-5)
    assert th.equal(greedy, ref_greedy)


# ---------------------------------------------------------------- DQN masks
def _dqn_model():
    env = AssemblySequenceEnv("airplane", invalid_action="raise")
    return MaskedDQN("MlpPolicy", DummyVecEnv([lambda: env]), seed=0, device="cpu",
                     policy_kwargs={"prerequisites": prerequisite_matrix(env.problem).tolist()})


def test_dqn_mask_from_observation_matches_the_environment():
    model = _dqn_model()
    _, observations, masks = reachable_observations(60)
    np.testing.assert_array_equal(model.policy.valid_actions(observations), masks)
    with th.no_grad():
        torch_masks = model.q_net.valid_mask(th.as_tensor(observations)).numpy()
    np.testing.assert_array_equal(torch_masks, masks)


def test_dqn_greedy_and_exploration_actions_are_valid():
    model = _dqn_model()
    rng = np.random.default_rng(2)
    obs = np.concatenate([rng.integers(0, 2, (500, 8)), rng.integers(0, 3, (500, 1))], axis=1)
    mask = model.policy.valid_actions(obs)
    obs, mask = obs[mask.any(axis=1)], mask[mask.any(axis=1)]  # states with a valid action
    rows = np.arange(len(obs))
    # Greedy, through PyTorch (a trained model's policy) and the NumPy rollout path.
    greedy, _ = model.predict(obs, deterministic=True)
    assert mask[rows, greedy].all()
    model.exploration_rate = 0.0
    behaviour, _ = model.predict(obs, deterministic=False)
    np.testing.assert_array_equal(behaviour, greedy)
    for single in obs[:20]:  # unbatched observations too
        action, _ = model.predict(single, deterministic=False)
        assert np.ndim(action) == 0 and model.policy.valid_actions(single[None])[0, action]
    # Epsilon exploration and the warm-up before learning_starts: uniform over valid actions.
    model.exploration_rate = 1.0
    start = np.zeros((3000, 9), dtype=np.int64)  # the initial state: tasks 1, 7 and 8 are valid
    explored, _ = model.predict(start, deterministic=False)
    counts = np.bincount(explored, minlength=8)
    assert counts.sum() == 3000 and set(np.flatnonzero(counts)) == {0, 6, 7}
    assert counts[[0, 6, 7]].min() > 850  # 1000 expected each
    for _ in range(5):
        explored, _ = model.predict(obs, deterministic=False)
        assert mask[rows, explored].all()
        model._last_obs = obs
        warm, buffer_actions = model._sample_action(learning_starts=10**9, n_envs=len(obs))
        assert mask[rows, warm].all() and np.array_equal(warm, buffer_actions)
    # Masked Q-values: invalid actions get INVALID_Q in online and target network alike.
    with th.no_grad():
        for net in (model.q_net, model.q_net_target):
            q = net(th.as_tensor(obs)).numpy()
            assert (q[~mask] == INVALID_Q).all() and (q[mask] > INVALID_Q / 2).all()


def test_dqn_target_max_over_a_terminal_state_is_finite_and_vanishes():
    model = _dqn_model()
    terminal = th.as_tensor(np.array([[1] * 8 + [1], [1] * 8 + [2]]))
    with th.no_grad():
        next_q = model.q_net_target(terminal).max(dim=1).values.reshape(-1, 1)
    assert th.isfinite(next_q).all() and (next_q == INVALID_Q).all()
    rewards, dones = th.tensor([[0.7], [-1.0]]), th.ones(2, 1)
    target = rewards + (1 - dones) * model.gamma * next_q  # SB3 DQN's 1-step target
    assert th.equal(target, rewards)
