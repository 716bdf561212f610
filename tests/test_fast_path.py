"""The NumPy fast path (one-hot encoding, forward passes) and the open-task mask on observations."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from reference import reachable_observations
from stable_baselines3.common.preprocessing import preprocess_obs
from torch import nn

from hrc_asp.errors import ConfigurationError
from hrc_asp.policies.fast_path import (
    NumpyMirror,
    OneHotMultiDiscrete,
    noisy_layer,
    numpy_chain,
    run_chain,
    run_layers,
)
from hrc_asp.policies.masking import ObservationMask, prerequisite_matrix, valid_action_mask
from hrc_asp.policies.rainbow.noisy import NoisyLinear

SPACE = spaces.MultiDiscrete([2, 2, 2, 2, 2, 2, 2, 2, 3])


def _observations(n: int = 300, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.integers(0, 2, (n, 8)), rng.integers(0, 3, (n, 1))], axis=1)


def test_one_hot_is_sb3s_preprocessing_in_all_three_forms():
    one_hot = OneHotMultiDiscrete(SPACE)
    assert one_hot.usable and one_hot.width == 19
    obs = _observations()
    expected = preprocess_obs(th.as_tensor(obs), SPACE).numpy()
    np.testing.assert_array_equal(one_hot.tensor(th.as_tensor(obs)).numpy(), expected)
    dense = one_hot.dense(obs)
    assert dense.dtype == np.float32
    np.testing.assert_array_equal(dense, expected)
    hot = one_hot.hot(obs)
    np.testing.assert_array_equal(np.sort(np.flatnonzero(dense[0])), np.sort(hot[0]))
    assert not OneHotMultiDiscrete(spaces.Box(0, 1, (3,))).usable
    assert not OneHotMultiDiscrete(spaces.MultiDiscrete([[2, 2], [2, 2]])).usable


@pytest.mark.parametrize("activation", [nn.Tanh, nn.ReLU])
def test_numpy_chain_computes_the_torch_modules(activation):
    th.manual_seed(0)
    net = nn.Sequential(nn.Linear(19, 16), activation(), nn.Linear(16, 8))
    layers = numpy_chain(nn.Flatten(), net)
    assert [kind for kind, _, _ in layers] == ["linear", activation.__name__, "linear"]
    one_hot = OneHotMultiDiscrete(SPACE)
    obs = _observations()
    with th.no_grad():
        expected = net(one_hot.tensor(th.as_tensor(obs))).numpy()
    np.testing.assert_allclose(run_chain(layers, one_hot.hot(obs)), expected, atol=1e-6)
    np.testing.assert_allclose(run_layers(layers, one_hot.dense(obs)), expected, atol=1e-6)
    # Anything but Linear/Tanh/ReLU (and containers) is not mirrored.
    assert numpy_chain(nn.Linear(4, 4), nn.Sigmoid()) is None
    assert numpy_chain(nn.Linear(4, 4, bias=False)) is None
    assert numpy_chain(nn.Tanh(), nn.Linear(4, 4)) is None  # must start with a linear layer


def test_noisy_layer_computes_noisy_linear():
    th.manual_seed(0)
    layer = NoisyLinear(19, 7)
    layer.reset_noise(th.Generator().manual_seed(3))
    x = OneHotMultiDiscrete(SPACE).dense(_observations(20))
    numpy_layer = [noisy_layer(layer.weight_mu, layer.bias_mu, layer.weight_sigma,
                               layer.bias_sigma, 0)]
    noise = th.cat([layer.epsilon_in, layer.epsilon_out]).numpy()
    with th.no_grad():
        noisy = layer(th.as_tensor(x)).numpy()
        layer.eval()
        plain = layer(th.as_tensor(x)).numpy()
    np.testing.assert_allclose(run_layers(numpy_layer, x, noise), noisy, atol=1e-6)
    np.testing.assert_allclose(run_layers(numpy_layer, x), plain, atol=1e-6)
    assert not np.allclose(noisy, plain)


def test_mirror_follows_in_place_updates_and_rebuilds_for_new_storage():
    net = nn.Sequential(nn.Linear(19, 4))
    mirror = NumpyMirror.of_chain(net)
    x = OneHotMultiDiscrete(SPACE).dense(_observations(5))
    first = mirror.get()
    with th.no_grad():
        net[0].weight.add_(1.0)  # in place: the same views see it
    assert mirror.get() is first
    np.testing.assert_allclose(run_layers(first, x), net(th.as_tensor(x)).detach().numpy(),
                               atol=1e-6)
    net[0].weight.data = net[0].weight.data.clone() * 2  # new storage: new views
    second = mirror.get()
    assert second is not first
    np.testing.assert_allclose(run_layers(second, x), net(th.as_tensor(x)).detach().numpy(),
                               atol=1e-6)
    built = []
    counted = NumpyMirror(net.parameters(), lambda: built.append(1) or len(built))
    assert counted.get() == counted.get() == 1


def test_open_task_rule_on_observations_numpy_and_torch_agree_with_the_environment():
    env, observations, masks = reachable_observations(40)
    prerequisites = prerequisite_matrix(env.problem)
    np.testing.assert_array_equal(valid_action_mask(observations, prerequisites), masks)
    np.testing.assert_array_equal(valid_action_mask(observations[3], prerequisites), masks[3])
    with th.no_grad():
        torch_masks = ObservationMask(prerequisites)(th.as_tensor(observations)).numpy()
    np.testing.assert_array_equal(torch_masks, masks)
    # Every observation, reachable or not: NumPy and PyTorch apply one rule.
    obs = _observations(500, seed=4)
    with th.no_grad():
        np.testing.assert_array_equal(
            valid_action_mask(obs, prerequisites),
            ObservationMask(prerequisites)(th.as_tensor(obs)).numpy())


def test_bad_learner_settings_raise_configuration_errors():
    from hrc_asp.policies.actor_critic import EntropySchedule
    from hrc_asp.policies.rainbow import check_support
    from hrc_asp.policies.rainbow.replay import SumTree

    with pytest.raises(ConfigurationError, match="ent_decay_fraction"):
        EntropySchedule(None, 0.1, 0.0, 0.0)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="C51 support"):
        check_support("rainbow", {"gamma": 0.99, "v_min": -1.0, "v_max": 1.0}, -1.0, 8)
    with pytest.raises(ConfigurationError, match="capacity"):
        SumTree(0)
