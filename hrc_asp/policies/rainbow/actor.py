"""Rainbow's Q-network evaluated in NumPy, for acting (one observation per environment step)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from torch import nn

from hrc_asp.policies.fast_path import Layer, NumpyMirror, run_layers
from hrc_asp.policies.masking import INVALID_Q, valid_action_mask
from hrc_asp.policies.rainbow.network import RainbowQNetwork


class _Views(NamedTuple):
    """NumPy views of a :class:`RainbowQNetwork`'s parameters and buffers."""

    trunk: list[Layer]
    advantage: list[Layer]
    value: list[Layer] | None
    support: np.ndarray
    prerequisites: np.ndarray | None


def _views(net: RainbowQNetwork) -> _Views:
    starts = net.noise_starts()
    mask = net.observation_mask
    return _Views(
        trunk=net.trunk.numpy_layers(starts),  # type: ignore[arg-type]
        advantage=net.advantage.numpy_layers(starts),  # type: ignore[arg-type]
        value=None if net.value is None else net.value.numpy_layers(starts),  # type: ignore[arg-type]
        support=net.support.detach().numpy(),
        prerequisites=None if mask is None else mask.prerequisites.detach().numpy())


class NumpyActor:
    """The Q-network's forward pass in NumPy, for acting.

    Acting evaluates the network on one observation per environment step; at that size each
    torch call costs microseconds of dispatch, NumPy's a fraction of that, which makes this about
    3x faster per step. It reads the network's parameters through NumPy views of the same
    memory (:class:`~hrc_asp.policies.fast_path.NumpyMirror`), so it always acts with the
    current weights, and it computes exactly what :meth:`RainbowQNetwork.forward` does (the
    tests compare the two), with the noise given as one vector of ``f(eps)`` values laid out
    like :meth:`RainbowQNetwork.reset_noise`'s. Only ReLU networks on MultiDiscrete
    observations qualify (:meth:`supports`).
    """

    def __init__(self, net: RainbowQNetwork) -> None:
        self.net = net
        self._mirror = NumpyMirror(net.parameters(), lambda: _views(net))

    @staticmethod
    def supports(net: RainbowQNetwork) -> bool:
        return (net._one_hot.usable and isinstance(net.trunk.activation, nn.ReLU)
                and net.support.device.type == "cpu")

    def views(self) -> _Views | None:
        """The views of the current weights; None when the network is not on the CPU."""
        return self._mirror.get()

    def _current(self) -> _Views:
        views = self._mirror.get()
        if views is None:
            raise RuntimeError("the NumPy actor needs the network's weights on the CPU")
        return views

    def q_values(self, obs: np.ndarray, noise: np.ndarray | None = None,
                 views: _Views | None = None) -> np.ndarray:
        """Q-values ``(B, A)`` of observations ``(B, D)``, masked like the network's.

        :param noise: ``f(eps)`` for every noisy layer (None: the layers' means)
        :param views: :meth:`views`, if at hand
        """
        v = views if views is not None else self._current()
        net = self.net
        n = obs.shape[0]
        x = run_layers(v.trunk, net._one_hot.dense(obs))
        logits = run_layers(v.advantage, x, noise).reshape(n, net.n_actions, net.n_atoms)
        if v.value is not None:
            value = run_layers(v.value, x, noise).reshape(n, 1, net.n_atoms)
            logits = value + logits - logits.mean(axis=1, keepdims=True)
        if net.distributional:
            e = np.exp(logits - logits.max(axis=2, keepdims=True))
            q = (e @ v.support) / e.sum(axis=2)
        else:
            q = logits[..., 0]
        if v.prerequisites is not None:
            q = np.where(valid_action_mask(obs, v.prerequisites), q, INVALID_Q)
        return q
