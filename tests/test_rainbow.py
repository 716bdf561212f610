"""Rainbow: its parts against hand-computed values, every switch, masking, learning, save/load."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch as th
from gymnasium import spaces

import hrc_asp
from hrc_asp.envs import AssemblySequenceEnv
from hrc_asp.policies import load_policy, rollout
from hrc_asp.policies.masking import INVALID_Q, prerequisite_matrix
from hrc_asp.policies.rainbow import (
    NumpyActor,
    Rainbow,
    RainbowMasked,
    RainbowQNetwork,
    categorical_projection,
    dueling_aggregate,
)
from hrc_asp.policies.rainbow.noisy import NoisyLinear
from hrc_asp.policies.rainbow.replay import (
    PrioritizedReplayBuffer,
    SumTree,
    importance_weights,
)

th.set_num_threads(1)


def penalize_env() -> AssemblySequenceEnv:
    return AssemblySequenceEnv(invalid_action="penalize")


def raise_env() -> AssemblySequenceEnv:
    return AssemblySequenceEnv(invalid_action="raise")


#: Tiny, fast runs: learning starts after a few episodes, small buffer and network.
TINY = {"learning_starts": 64, "buffer_size": 2000, "batch_size": 16, "train_freq": 4,
        "target_update_interval": 100, "net_arch": [16], "head_arch": [16], "atoms": 11}


# ---------------------------------------------------------------------------- C51 projection


def test_categorical_projection_by_hand():
    support = th.tensor([-1.0, 0.0, 1.0])  # dz = 1
    p = th.tensor([[0.2, 0.3, 0.5]] * 4)
    rewards = th.tensor([0.5, 1.0, -2.0, 0.25])
    discounts = th.tensor([0.5, 1.0, 0.0, 1.0])
    m = categorical_projection(p, rewards, discounts, support)
    # Row 0: r = 0.5, gamma = 0.5: Tz = 0.5 + 0.5 * [-1, 0, 1] = [0, 0.5, 1], so
    # b = (Tz + 1) / 1 = [1, 1.5, 2]: 0.2 all to atom 1; 0.3 split 0.15/0.15 to atoms 1, 2;
    # 0.5 all to atom 2: m = [0, 0.35, 0.65] (mean 0.65 = 0.5 + 0.5 * (-0.2 + 0.5)).
    # Row 1: r = 1, gamma = 1: Tz = [0, 1, 2] -> clipped [0, 1, 1]: m = [0, 0.2, 0.8].
    # Row 2: a terminal transition (discount 0), r = -2: Tz = -2 -> clipped -1: m = [1, 0, 0].
    # Row 3: r = 0.25, gamma = 1: Tz = [-0.75, 0.25, 1.25 -> 1], b = [0.25, 1.25, 2]:
    # 0.2 -> 0.15 to atom 0 and 0.05 to atom 1; 0.3 -> 0.225 to atom 1 and 0.075 to atom 2;
    # 0.5 -> atom 2: m = [0.15, 0.275, 0.575].
    expected = th.tensor([[0.0, 0.35, 0.65], [0.0, 0.2, 0.8], [1.0, 0.0, 0.0],
                          [0.15, 0.275, 0.575]])
    assert th.allclose(m, expected, atol=1e-6)
    assert th.allclose(m.sum(dim=1), th.ones(4))


def test_categorical_projection_keeps_the_mean_inside_the_support():
    support = th.linspace(-2.0, 2.0, 21)
    generator = th.Generator().manual_seed(0)
    p = th.softmax(th.randn(50, 21, generator=generator), dim=1)
    rewards = th.rand(50, generator=generator) * 0.4 - 0.2
    discounts = th.full((50,), 0.5)  # |r + 0.5 z| <= 1.2 < 2: nothing is clipped
    m = categorical_projection(p, rewards, discounts, support)
    assert th.allclose(m @ support, rewards + 0.5 * (p @ support), atol=1e-4)


# ---------------------------------------------------------------------------- sum-tree and PER


def test_sum_tree_prefix_sums_and_updates():
    tree = SumTree(5)  # stored in 8 leaves
    assert (tree.size, tree.depth) == (8, 3)
    tree.update([0, 1, 2, 3, 4], [1.0, 2.0, 3.0, 4.0, 0.0])
    assert tree.total == 10.0
    assert tree.tree[2] == 10.0 and tree.tree[4] == 3.0 and tree.tree[5] == 7.0
    # cumulative sums 1, 3, 6, 10: leaf i takes [cum(i-1), cum(i))
    values = [0.0, 0.99, 1.0, 2.99, 3.0, 5.99, 6.0, 9.99]
    assert tree.find_prefix_sum(values).tolist() == [0, 0, 1, 1, 2, 2, 3, 3]
    tree.update(1, 0.0)  # leaf 1 now unreachable: cumulative 1, 1, 4, 8
    assert tree.total == 8.0
    assert tree.find_prefix_sum([0.5, 1.0, 3.99, 4.0]).tolist() == [0, 2, 2, 3]
    tree.update([3, 3], [5.0, 0.5])  # a repeated leaf keeps its last priority
    assert tree[[0, 1, 2, 3]].tolist() == [1.0, 0.0, 3.0, 0.5]
    assert tree.total == 4.5
    with pytest.raises(IndexError):
        tree.update(5, 1.0)


def test_sum_tree_samples_in_proportion_to_priority():
    tree = SumTree(4)
    tree.update([0, 1, 2, 3], [1.0, 2.0, 3.0, 4.0])
    rng = np.random.default_rng(0)
    leaves = tree.find_prefix_sum(rng.random(40_000) * tree.total)
    frequencies = np.bincount(leaves, minlength=4) / leaves.size
    assert np.allclose(frequencies, [0.1, 0.2, 0.3, 0.4], atol=0.01)


def test_importance_weights_by_hand():
    # w_i = (N P(i))^-beta / max w: N = 10, beta = 0.5, P = [0.1, 0.2, 0.4, 0.3]
    # -> (1, 2, 4, 3)^-0.5 = [1, 0.7071, 0.5, 0.5774], max 1.
    weights = importance_weights(np.array([0.1, 0.2, 0.4, 0.3]), 10, 0.5)
    assert np.allclose(weights, [1.0, 1 / math.sqrt(2), 0.5, 1 / math.sqrt(3)])
    assert np.allclose(importance_weights(np.array([0.1, 0.2]), 10, 0.0), [1.0, 1.0])


def _buffer(alpha: float, n_steps: int = 1, gamma: float = 0.5) -> PrioritizedReplayBuffer:
    box = spaces.Box(-10, 10, shape=(1,), dtype=np.float32)
    buffer = PrioritizedReplayBuffer(16, box, spaces.Discrete(2), device="cpu", n_steps=n_steps,
                                     gamma=gamma, alpha=alpha, epsilon=1e-6)
    # one episode of three steps, rewards 1, 2, 3, observations 0 -> 1 -> 2 -> 3
    for t in range(3):
        buffer.add(np.array([[t]]), np.array([[t + 1]]), np.array([0]), np.array([t + 1.0]),
                   np.array([t == 2]), [{}])
    return buffer


def test_prioritized_buffer_weights_follow_the_tree():
    buffer = _buffer(alpha=0.5)
    assert np.allclose(buffer.tree[[0, 1, 2]], 1.0)  # new transitions: max priority
    buffer.update_priorities(np.array([0, 1, 2]), np.array([1.0, 4.0, 9.0]))
    # p^alpha = (1, 2, 3) (+ epsilon): P = (1, 2, 3) / 6, N = 3
    assert np.allclose(buffer.tree[[0, 1, 2]], [1.0, 2.0, 3.0], atol=1e-4)
    assert buffer.max_priority == pytest.approx(9.0)
    np.random.seed(0)
    batch = buffer.sample_prioritized(6, beta=1.0)
    probabilities = np.array([1.0, 2.0, 3.0])[batch.indices] / 6.0
    expected = (3 * probabilities) ** -1.0
    assert np.allclose(batch.weights.numpy(), expected / expected.max(), atol=1e-4)
    # stratified: six equal slices of the total 6 -> leaves 0, 1, 1, 2, 2, 2
    assert batch.indices.tolist() == [0, 1, 1, 2, 2, 2]


def test_prioritized_buffer_gives_n_step_returns():
    buffer = _buffer(alpha=1.0, n_steps=2, gamma=0.5)
    np.random.seed(0)
    buffer.update_priorities(np.array([1, 2]), np.array([0.0, 0.0]))  # only index 0 is drawn
    batch = buffer.sample_prioritized(4, beta=0.4)
    assert batch.indices.tolist() == [0, 0, 0, 0]
    samples = batch.samples
    # from step 0: 1 + 0.5 * 2 = 2, then bootstrap from observation 2 with gamma^2 = 0.25
    assert samples.rewards[:, 0].tolist() == [2.0] * 4
    assert samples.discounts[:, 0].tolist() == [0.25] * 4
    assert samples.next_observations[:, 0].tolist() == [2.0] * 4
    assert samples.dones[:, 0].tolist() == [0.0] * 4


def test_prioritized_buffer_needs_one_env():
    with pytest.raises(ValueError, match="single environment"):
        PrioritizedReplayBuffer(8, spaces.Box(0, 1, (1,)), spaces.Discrete(2), n_envs=2)


# ---------------------------------------------------------------------------- noisy nets


def test_noisy_linear_noise():
    th.manual_seed(0)
    layer = NoisyLinear(5, 3, sigma0=0.5)
    assert layer.epsilon_in.shape == (5,) and layer.epsilon_out.shape == (3,)
    assert layer.weight_epsilon.shape == (3, 5)
    assert th.allclose(layer.weight_epsilon, th.outer(layer.epsilon_out, layer.epsilon_in))
    assert th.allclose(layer.weight_sigma, th.full((3, 5), 0.5 / math.sqrt(5)))
    x = th.randn(4, 5)
    layer.train()
    first = layer(x)
    assert th.equal(first, layer(x))  # the noise holds until reset_noise
    layer.reset_noise()
    assert not th.allclose(first, layer(x))  # new noise, new outputs
    expected = x @ (layer.weight_mu + layer.weight_sigma * layer.weight_epsilon).T \
        + layer.bias_mu + layer.bias_sigma * layer.epsilon_out
    assert th.allclose(layer(x), expected, atol=1e-6)
    layer.eval()  # evaluation: the mean weights, whatever the noise
    assert th.allclose(layer(x), x @ layer.weight_mu.T + layer.bias_mu, atol=1e-6)


def test_noisy_linear_factorized_noise_is_seeded():
    layer = NoisyLinear(4, 2)
    layer.reset_noise(th.Generator().manual_seed(7))
    first = layer.weight_epsilon.clone()
    layer.reset_noise(th.Generator().manual_seed(7))
    assert th.equal(first, layer.weight_epsilon)
    # f(x) = sign(x) sqrt|x| of standard normal draws
    draws = th.randn(6, generator=th.Generator().manual_seed(7))
    scaled = draws.sign() * draws.abs().sqrt()
    assert th.allclose(layer.epsilon_in, scaled[:4]) and th.allclose(layer.epsilon_out, scaled[4:])


# ---------------------------------------------------------------------------- network


def test_dueling_aggregation_by_hand():
    value = th.tensor([[[1.0]]])  # (B=1, 1, K=1)
    advantage = th.tensor([[[1.0], [2.0], [3.0]]])  # (1, A=3, 1), mean 2
    assert dueling_aggregate(value, advantage)[0, :, 0].tolist() == [0.0, 1.0, 2.0]
    # per atom for C51, and the mean over actions is V
    value = th.tensor([[[0.5, -1.0]]])
    advantage = th.tensor([[[1.0, 0.0], [3.0, 4.0]]])
    q = dueling_aggregate(value, advantage)
    assert q[0].tolist() == [[-0.5, -3.0], [1.5, 1.0]]
    assert th.allclose(q.mean(dim=1, keepdim=True), value)


def _network(**kwargs) -> RainbowQNetwork:
    env = raise_env()
    from stable_baselines3.common.torch_layers import FlattenExtractor

    return RainbowQNetwork(env.observation_space, env.action_space,
                           FlattenExtractor(env.observation_space), 19, **kwargs)


def test_masked_network_gives_invalid_actions_invalid_q():
    env = raise_env()
    net = _network(n_atoms=11, prerequisites=prerequisite_matrix(env.problem).tolist())
    observation, info = env.reset(seed=0)
    q = net(th.as_tensor(observation[None]))
    assert ((q[0] == INVALID_Q) == th.as_tensor(~info["action_mask"])).all()
    unmasked = _network(n_atoms=11)(th.as_tensor(observation[None]))
    assert (unmasked > INVALID_Q).all()


@pytest.mark.parametrize("distributional", [True, False])
@pytest.mark.parametrize("dueling", [True, False])
def test_network_shapes(distributional, dueling):
    net = _network(distributional=distributional, dueling=dueling, n_atoms=11)
    obs = th.zeros(5, 9, dtype=th.long)
    assert net.logits(obs).shape == (5, 8, 11 if distributional else 1)
    assert net(obs).shape == (5, 8)
    if distributional:  # the expected value under the softmax over atoms
        expected = (th.softmax(net.logits(obs), dim=2) * net.support).sum(dim=2)
        assert th.allclose(net(obs), expected, atol=1e-6)


@pytest.mark.parametrize("masked", [True, False])
@pytest.mark.parametrize("parts", [{}, {"dueling": False, "distributional": False},
                                   {"noisy": False}])
def test_numpy_actor_matches_the_network(masked, parts):
    env = raise_env()
    prerequisites = prerequisite_matrix(env.problem).tolist() if masked else None
    th.manual_seed(0)
    net = _network(n_atoms=11, prerequisites=prerequisites, **parts)
    actor = NumpyActor(net)
    assert NumpyActor.supports(net)
    obs = np.array([env.reset(seed=0)[0], [1, 0, 0, 1, 0, 0, 1, 0, 1], [1] * 8 + [2]])
    net.eval()
    with th.no_grad():
        expected = net(th.as_tensor(obs)).numpy()
    assert np.allclose(actor.q_values(obs), expected, atol=1e-4)
    if net.noisy:  # the same noise vector in both
        net.train()
        net.reset_noise(th.Generator().manual_seed(1))
        noise = th.cat([th.cat([m.epsilon_in, m.epsilon_out]) for m in net._noisy_layers])
        with th.no_grad():
            noisy = net(th.as_tensor(obs)).numpy()
        assert not np.allclose(noisy, expected)
        assert np.allclose(actor.q_values(obs, noise.numpy()), noisy, atol=1e-4)
    with th.no_grad():  # the actor reads the live weights
        for p in net.parameters():
            p.add_(0.1)
    net.eval()
    with th.no_grad():
        assert np.allclose(actor.q_values(obs), net(th.as_tensor(obs)).numpy(), atol=1e-4)


# ---------------------------------------------------------------------------- trainers


def test_hyperparameters():
    with pytest.raises(ValueError, match="'learnign_rate'"):
        Rainbow.merged_hyperparameters({"learnign_rate": 1e-3})
    # The two agents differ only where invalid actions change the returns and the exploration
    # (hrc_asp.policies.rainbow.defaults says why).
    assert Rainbow.defaults.keys() == RainbowMasked.defaults.keys()
    assert {key for key, value in Rainbow.defaults.items()
            if RainbowMasked.defaults[key] != value} == {"v_min", "sigma0", "gamma"}


@pytest.mark.parametrize("switch", [
    {"double": False}, {"prioritized": False}, {"dueling": False}, {"n_steps": 1},
    {"distributional": False}, {"noisy": False},
    {"double": False, "prioritized": False, "dueling": False, "n_steps": 1,
     "distributional": False, "noisy": False},
], ids=["double", "prioritized", "dueling", "n_steps", "distributional", "noisy", "all"])
def test_each_part_can_be_switched_off(switch):
    result = RainbowMasked(raise_env, 1, **{**TINY, **switch}).learn(40)
    model = result.policy.model
    assert len(result.records) == 40 and model._n_updates > 0
    assert result.hyperparameters == {**RainbowMasked.defaults, **TINY, **switch}
    if switch.get("noisy", True):
        assert model.exploration_rate == 0.0  # noisy nets explore, not epsilon
    else:
        assert 0.0 < model.exploration_rate <= 1.0
    assert all(th.isfinite(p).all() for p in model.policy.parameters())


# ---------------------------------------------------------------------------- learning

#: Short runs with the study's hyperparameters (each about 10 s on one core).
EPISODES = 2000


@pytest.fixture(scope="module")
def random_records():
    return hrc_asp.train("random", "airplane", episodes=EPISODES).records


@pytest.fixture(scope="module")
def trained():
    # Each in its own environment: the masked agent's raises on an invalid action.
    return {name: hrc_asp.train(name, "airplane", episodes=EPISODES)
            for name in ("rainbow", "rainbow-masked")}


def _late_time(records) -> float:
    """Mean deterministic time of the finished episodes among the last 300."""
    late = [r.deterministic_time for r in records[-300:] if r.finished]
    assert len(late) > 200
    return float(np.mean(late))


@pytest.mark.parametrize("name", ["rainbow", "rainbow-masked"])
def test_learns_better_than_random(name, trained, random_records):
    records = trained[name].records
    assert _late_time(records) < _late_time(random_records) - 0.25
    assert sum(r.unwanted for r in records) < sum(r.unwanted for r in random_records)


def test_masked_rainbow_never_takes_an_invalid_action(trained):
    assert all(r.invalid_actions == 0 for r in trained["rainbow-masked"].records)
    assert sum(r.invalid_actions for r in trained["rainbow"].records) > 0  # it has to learn


@pytest.mark.parametrize("name", ["rainbow", "rainbow-masked"])
def test_save_load_rollout(name, trained, tmp_path):
    result = trained[name]
    folder = result.policy.save(tmp_path / name)
    policy = load_policy(folder)
    assert policy.algorithm == name
    env = penalize_env() if name == "rainbow" else raise_env()
    info = rollout(policy, env, seed=0)
    assert info["finished"] and len(info["sequence"]) == 8
    # the same greedy actions as the policy in memory
    assert rollout(result.policy, env, seed=0)["sequence"] == info["sequence"]


def test_package_only_re_exports_its_modules_names():
    import hrc_asp.policies.rainbow as rainbow

    for name in rainbow.__all__:
        obj = getattr(rainbow, name)
        home = getattr(obj, "__module__", None) or "hrc_asp.policies.rainbow.training"
        assert home.startswith("hrc_asp.policies.rainbow."), (name, home)
    defined = {name for name, obj in vars(rainbow).items()
               if getattr(obj, "__module__", None) == "hrc_asp.policies.rainbow"}
    assert not defined
