"""Factorized Gaussian noisy linear layer (Fortunato et al. 2018, "Noisy Networks for Exploration").

Written here because neither PyTorch nor Stable-Baselines3 has one; it is a few lines. The layer
computes ``y = (mu_w + sigma_w * eps_w) x + mu_b + sigma_b * eps_b`` with factorized noise
``eps_w = f(eps_out) f(eps_in)^T``, ``eps_b = f(eps_out)``, ``f(x) = sign(x) sqrt(|x|)``, so one
noise sample costs ``in + out`` normal draws instead of ``in * out``.

Noise is used in training mode only; in evaluation mode (``module.eval()``) the layer is the plain
linear layer of its means, which is what greedy evaluation wants. The noise is held fixed between
calls to :meth:`NoisyLinear.reset_noise` (the agent resamples it at every acting step and every
gradient step).
"""

from __future__ import annotations

import math

import torch as th
from torch import nn
from torch.nn import functional as F


def scaled_noise(size: int, generator: th.Generator | None, like: th.Tensor) -> th.Tensor:
    """``f(x) = sign(x) sqrt(|x|)`` of standard normal draws."""
    x = th.randn(size, generator=generator, device=like.device, dtype=like.dtype)
    return x.sign() * x.abs().sqrt()


class NoisyLinear(nn.Module):
    """A linear layer with learned, factorized Gaussian noise on its weights and biases.

    :param in_features: input size ``p``
    :param out_features: output size ``q``
    :param sigma0: initial noise scale; ``sigma`` starts at ``sigma0 / sqrt(p)`` (the paper's 0.5)
    """

    def __init__(self, in_features: int, out_features: int, sigma0: float = 0.5) -> None:
        super().__init__()
        self.in_features = in_features
        self.out_features = out_features
        self.sigma0 = float(sigma0)
        self.weight_mu = nn.Parameter(th.empty(out_features, in_features))
        self.weight_sigma = nn.Parameter(th.empty(out_features, in_features))
        self.bias_mu = nn.Parameter(th.empty(out_features))
        self.bias_sigma = nn.Parameter(th.empty(out_features))
        # The factors of the noise; the weight noise is their outer product.
        self.register_buffer("epsilon_in", th.zeros(in_features))
        self.register_buffer("epsilon_out", th.zeros(out_features))
        self.reset_parameters()
        self.reset_noise()

    def reset_parameters(self) -> None:
        """The paper's initialization for factorized noise: U(+-1/sqrt(p)), sigma0/sqrt(p)."""
        bound = 1.0 / math.sqrt(self.in_features)
        nn.init.uniform_(self.weight_mu, -bound, bound)
        nn.init.uniform_(self.bias_mu, -bound, bound)
        nn.init.constant_(self.weight_sigma, self.sigma0 * bound)
        nn.init.constant_(self.bias_sigma, self.sigma0 * bound)

    @th.no_grad()
    def reset_noise(self, generator: th.Generator | None = None) -> None:
        """Draw new noise (from ``generator`` if given, else torch's global generator)."""
        self.set_noise(scaled_noise(self.in_features + self.out_features, generator,
                                     self.epsilon_in))

    def set_noise(self, scaled: th.Tensor) -> None:
        """Use ``scaled`` (``in + out`` values of ``f(eps)``) as the noise factors, without a copy:
        a network draws one vector for all its noisy layers and hands out slices."""
        self._buffers["epsilon_in"] = scaled[: self.in_features]
        self._buffers["epsilon_out"] = scaled[self.in_features:]

    @property
    def weight_epsilon(self) -> th.Tensor:
        """The current weight noise, ``(out_features, in_features)``."""
        return th.outer(self.epsilon_out, self.epsilon_in)

    def forward(self, x: th.Tensor) -> th.Tensor:
        if not self.training:
            return F.linear(x, self.weight_mu, self.bias_mu)
        # One matrix product with the noisy weights (cheaper for a batch than the two products
        # of mu x + eps_out * (sigma (eps_in * x))).
        weight = th.addcmul(self.weight_mu, self.weight_sigma, self.weight_epsilon)
        bias = th.addcmul(self.bias_mu, self.bias_sigma, self.epsilon_out)
        return F.linear(x, weight, bias)

    def extra_repr(self) -> str:
        return f"in_features={self.in_features}, out_features={self.out_features}, " \
               f"sigma0={self.sigma0}"
