"""Rainbow's Q-network: a plain trunk, then dueling streams of noisy layers with C51 outputs.

Every part can be switched off (one stream, plain layers, one Q-value per action). With the
problem's prerequisite matrix the network masks invalid actions itself, reading the valid ones
from each observation (:class:`~hrc_asp.policies.masking.ObservationMask`).
"""

from __future__ import annotations

import itertools
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import PyTorchObs
from torch import nn

from hrc_asp.errors import ConfigurationError
from hrc_asp.policies.fast_path import (
    Layer,
    OneHotMultiDiscrete,
    activation_layer,
    linear_layer,
    noisy_layer,
)
from hrc_asp.policies.masking import ObservationMask, mask_q_values
from hrc_asp.policies.rainbow.distributional import atom_support
from hrc_asp.policies.rainbow.noisy import NoisyLinear, scaled_noise


def dueling_aggregate(value: th.Tensor, advantage: th.Tensor) -> th.Tensor:
    """``Q = V + A - mean_a A`` (Wang et al. 2016); ``value (B, 1, K)``, ``advantage (B, A, K)``.

    For C51 (``K`` atoms) it combines the logits atom by atom, as in Rainbow.
    """
    return value + advantage - advantage.mean(dim=1, keepdim=True)


class _Stack(nn.Module):
    """Layers with an activation between them, run without per-module call overhead (this
    network's forward runs once per environment step, where that overhead dominates)."""

    def __init__(self, sizes: list[int], out: int | None, activation: nn.Module,
                 layer: Any) -> None:
        super().__init__()
        dims = [*sizes, out] if out is not None else list(sizes)
        self.layers = nn.ModuleList(layer(a, b) for a, b in itertools.pairwise(dims))
        self.activation = activation
        self._activated = [i < len(self.layers) - 1 or out is None
                           for i in range(len(self.layers))]

    def forward(self, x: th.Tensor) -> th.Tensor:
        for module, activated in zip(self.layers, self._activated, strict=True):
            x = module.forward(x)
            if activated:
                x = self.activation.forward(x)
        return x

    def numpy_layers(self, noise_starts: dict[int, int]) -> list[Layer | None]:
        """The stack as a :mod:`~hrc_asp.policies.fast_path` chain (views of its parameters);
        ``noise_starts`` maps each noisy layer (by ``id``) to its slice of the noise vector."""
        layers: list[Layer | None] = []
        for module, activated in zip(self.layers, self._activated, strict=True):
            if isinstance(module, NoisyLinear):
                layers.append(noisy_layer(module.weight_mu, module.bias_mu, module.weight_sigma,
                                          module.bias_sigma, noise_starts[id(module)]))
            else:
                layers.append(linear_layer(module))  # type: ignore[arg-type]
            if activated:
                layers.append(activation_layer(self.activation))
        return layers


class RainbowQNetwork(nn.Module):
    """The Q-network: a plain trunk, then one stream (or value and advantage streams, dueling)
    of noisy (or plain) layers giving ``K`` logits per action (C51) or one Q-value.

    With ``prerequisites`` (the problem's prerequisite matrix) the Q-values of invalid actions
    are :data:`~hrc_asp.policies.masking.INVALID_Q`, the mask read from the observation.
    """

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Discrete,
                 features_extractor: BaseFeaturesExtractor, features_dim: int,
                 net_arch: list[int] | None = None, activation_fn: type[nn.Module] = nn.ReLU,
                 normalize_images: bool = True, head_arch: list[int] | None = None,
                 dueling: bool = True, noisy: bool = True, sigma0: float = 0.5,
                 distributional: bool = True, n_atoms: int = 51, v_min: float = -2.0,
                 v_max: float = 2.0, prerequisites: list[list[float]] | None = None) -> None:
        super().__init__()
        self.observation_space = observation_space
        self.action_space = action_space
        self.features_extractor = features_extractor
        self.normalize_images = normalize_images
        self.net_arch = list(net_arch if net_arch is not None else [64])
        self.head_arch = list(head_arch if head_arch is not None else [64])
        self.dueling, self.noisy, self.distributional = bool(dueling), bool(noisy), \
            bool(distributional)
        self.n_actions = int(action_space.n)
        self.n_atoms = int(n_atoms) if self.distributional else 1
        if self.distributional and (self.n_atoms < 2 or not v_min < v_max):
            raise ConfigurationError(f"C51 needs atoms >= 2 and v_min < v_max, got {n_atoms}, "
                                     f"[{v_min}, {v_max}]")

        activation = activation_fn()
        self.trunk = _Stack([features_dim, *self.net_arch], None, activation, nn.Linear)
        if self.noisy:
            def layer(a: int, b: int) -> nn.Module:
                return NoisyLinear(a, b, sigma0)
        else:
            layer = nn.Linear
        head = [([features_dim, *self.net_arch])[-1], *self.head_arch]
        self.advantage = _Stack(head, self.n_actions * self.n_atoms, activation, layer)
        self.value = _Stack(head, self.n_atoms, activation, layer) if self.dueling else None
        self._noisy_layers = [m for m in self.modules() if isinstance(m, NoisyLinear)]
        self._noise_size = sum(m.in_features + m.out_features for m in self._noisy_layers)
        self.register_buffer("support", atom_support(v_min, v_max, self.n_atoms),
                             persistent=False)
        self.observation_mask = (ObservationMask(prerequisites) if prerequisites is not None
                                 else None)
        # SB3's preprocess_obs gives the same features, one one_hot call per digit.
        self._one_hot = OneHotMultiDiscrete(observation_space)

    @property
    def masked(self) -> bool:
        return self.observation_mask is not None

    def noise_starts(self) -> dict[int, int]:
        """Where each noisy layer's noise starts in :meth:`reset_noise`'s vector (by ``id``)."""
        starts, start = {}, 0
        for layer in self._noisy_layers:
            starts[id(layer)] = start
            start += layer.in_features + layer.out_features
        return starts

    @th.no_grad()
    def reset_noise(self, generator: th.Generator | None = None) -> None:
        """New noise for every noisy layer (one draw, sliced among the layers)."""
        if not self._noisy_layers:
            return
        noise = scaled_noise(self._noise_size, generator, self.support)
        start = 0
        for layer in self._noisy_layers:
            stop = start + layer.in_features + layer.out_features
            layer.set_noise(noise[start:stop])
            start = stop

    def set_noise(self, on: bool) -> None:
        """Switch the noisy layers' noise on or off (their training flag) and nothing else."""
        for layer in self._noisy_layers:
            layer.__dict__["training"] = on  # skips nn.Module.__setattr__ (once per step)

    def features(self, obs: th.Tensor) -> th.Tensor:
        if self._one_hot.usable:
            return self._one_hot.tensor(obs)
        return self.features_extractor(preprocess_obs(obs, self.observation_space,
                                                      normalize_images=self.normalize_images))

    def valid_mask(self, obs: th.Tensor) -> th.Tensor | None:
        """Valid actions ``(B, A)`` computed from the observations (None when unmasked)."""
        return None if self.observation_mask is None else self.observation_mask(obs)

    def logits(self, obs: th.Tensor) -> th.Tensor:
        """``(B, A, K)``: C51 logits, or the Q-values when ``K = 1`` (not distributional)."""
        hidden = self.trunk(self.features(obs))
        advantage = self.advantage(hidden).reshape(-1, self.n_actions, self.n_atoms)
        if self.value is None:
            return advantage
        return dueling_aggregate(self.value(hidden).reshape(-1, 1, self.n_atoms), advantage)

    def q_values(self, obs: th.Tensor, logits: th.Tensor | None = None) -> th.Tensor:
        """Q-values ``(B, A)`` (C51: expected values), invalid actions at ``INVALID_Q`` when
        masked; pass ``logits`` if they are at hand."""
        if logits is None:
            logits = self.logits(obs)
        # C51: softmax, not log_softmax().exp(): torch's exp leaves its vector path for inputs
        # below ~-87, which C51's log-probabilities reach, and gets ~50x slower.
        q = (th.softmax(logits, dim=2) @ self.support if self.distributional
             else logits[..., 0])
        mask = self.valid_mask(obs)
        return q if mask is None else mask_q_values(q, mask)

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        """Q-values ``(B, A)``, invalid actions at ``INVALID_Q`` when masked."""
        return self.q_values(obs)  # type: ignore[arg-type]

    def _predict(self, observation: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        return self(observation).argmax(dim=1).reshape(-1)

    def set_training_mode(self, mode: bool) -> None:
        self.train(mode)
