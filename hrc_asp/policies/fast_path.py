"""Acting without PyTorch's per-call overhead: one-hot encoding and NumPy forward passes.

A trial is tens of thousands of single environment steps, and each step evaluates a small
network on one observation. At that size PyTorch's dispatch, not arithmetic, is most of the
cost, so the learners (A2C, PPO, DQN and Rainbow) act through what this module offers:

- :class:`OneHotMultiDiscrete`: Stable-Baselines3's ``preprocess_obs`` one-hot encoding of a
  1-D ``MultiDiscrete`` observation, as one ``scatter`` in PyTorch, as hot columns, or as a
  dense NumPy matrix;
- :func:`numpy_chain`, :func:`run_layers` and :func:`run_chain`: a network's forward pass in
  NumPy on *views* of its parameters (no copy), so that it always acts with the current
  weights; :class:`NumpyMirror` rebuilds the views when a parameter's storage changes.

A chain is a list of layers, each a tuple ``(kind, weight, bias)``: ``"linear"`` with the
transposed weight ``(in, out)`` and the bias, ``"noisy"`` (a factorized-Gaussian layer, see
:func:`noisy_layer`), or an activation ``"Tanh"`` / ``"ReLU"`` (weight and bias None). Every
layer computes in float32 the operations of its PyTorch module (the tests check agreement to
float32 rounding; the study's logs, which depend on every greedy choice, are unchanged).

The first layer of a one-hot input can be evaluated two ways, which round differently in the
last bit: :func:`run_chain` sums the weight rows at the hot columns (A2C, PPO, DQN);
``run_layers(layers, one_hot.dense(obs))`` multiplies the dense one-hot matrix (Rainbow's
actor). Each learner keeps its way, so that its results stay reproducible.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, Generic, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import FlattenExtractor
from torch import nn

#: One layer of a NumPy chain: ``(kind, weight, bias)`` (see the module docstring).
Layer = tuple[str, Any, Any]

T = TypeVar("T")


class OneHotMultiDiscrete:
    """SB3's ``preprocess_obs`` one-hot encoding of a 1-D ``MultiDiscrete`` observation, fast.

    Digit ``j`` with value ``v`` sets column ``offsets[j] + v``: one ``scatter`` in PyTorch
    (:meth:`tensor`), the hot columns (:meth:`hot`, for :func:`run_chain`) or the dense
    float32 matrix (:meth:`dense`) in NumPy. ``usable`` is False for any other space.
    """

    def __init__(self, space: spaces.Space) -> None:
        self.usable = isinstance(space, spaces.MultiDiscrete) and space.nvec.ndim == 1
        if self.usable:
            nvec = space.nvec.astype(np.int64)
            self.offsets = np.concatenate([[0], np.cumsum(nvec)[:-1]])[None, :]
            self.offsets_tensor = th.as_tensor(self.offsets)
            self.width = int(nvec.sum())

    def tensor(self, obs: th.Tensor) -> th.Tensor:
        """The one-hot features ``(batch, width)`` of a batch of observations, in PyTorch."""
        index = obs.long().reshape(obs.shape[0], -1) + self.offsets_tensor.to(obs.device)
        out = th.zeros(obs.shape[0], self.width, device=obs.device)
        return out.scatter_(1, index, 1.0)

    def hot(self, obs: np.ndarray) -> np.ndarray:
        """The hot columns ``(batch, digits)`` of a batch of observations."""
        return np.asarray(obs).astype(np.int64).reshape(len(obs), -1) + self.offsets

    def dense(self, obs: np.ndarray) -> np.ndarray:
        """The one-hot features ``(batch, width)`` of a batch of observations, float32."""
        hot = self.hot(obs)
        x = np.zeros((hot.shape[0], self.width), dtype=np.float32)
        x[np.arange(hot.shape[0])[:, None], hot] = 1.0
        return x


def _array(tensor: th.Tensor) -> np.ndarray:
    return tensor.detach().numpy()


def linear_layer(module: nn.Linear) -> Layer | None:
    """The chain layer of a ``Linear`` module (views of its parameters); None without bias."""
    if module.bias is None:
        return None
    return ("linear", _array(module.weight).T, _array(module.bias))


def noisy_layer(weight_mu: th.Tensor, bias_mu: th.Tensor, weight_sigma: th.Tensor,
                bias_sigma: th.Tensor, noise_start: int) -> Layer:
    """The chain layer of a factorized-Gaussian noisy layer (Fortunato et al. 2018).

    Its noise is ``f(eps_in)`` then ``f(eps_out)`` at ``noise_start`` of the noise vector given
    to :func:`run_layers`; without one it is the plain layer of the means.
    """
    n_out, n_in = weight_mu.shape
    a, b = noise_start, noise_start + n_in
    return ("noisy", (_array(weight_mu), _array(weight_sigma), _array(bias_sigma), a, b,
                      b + n_out), _array(bias_mu))


def activation_layer(module: nn.Module) -> Layer | None:
    """The chain layer of a ``Tanh`` or ``ReLU`` module; None for any other."""
    if isinstance(module, nn.Tanh | nn.ReLU):
        return (type(module).__name__, None, None)
    return None


def numpy_chain(*modules: nn.Module) -> list[Layer] | None:
    """NumPy views of a chain of Linear/Tanh/ReLU modules, or None if it holds anything else.

    The views share memory with the parameters (no copy) and so follow the optimizer's in-place
    updates; rebuild them if a parameter tensor is replaced (:class:`NumpyMirror` does).
    """
    layers: list[Layer] = []
    for module in modules:
        for layer in module.modules():
            if isinstance(layer, nn.Linear):
                converted = linear_layer(layer)
            elif isinstance(layer, nn.Sequential | nn.Identity | nn.Flatten | FlattenExtractor):
                continue
            else:
                converted = activation_layer(layer)
            if converted is None:
                return None
            layers.append(converted)
    return layers if layers and layers[0][0] == "linear" else None


def run_layers(layers: list[Layer], x: np.ndarray, noise: np.ndarray | None = None
               ) -> np.ndarray:
    """The chain on inputs ``x`` (batch, features); ``noise`` feeds its noisy layers."""
    for kind, weight, bias in layers:
        if kind == "linear":
            x = x @ weight + bias
        elif kind == "ReLU":
            x = np.maximum(x, 0.0)
        elif kind == "Tanh":
            x = np.tanh(x)
        else:  # noisy
            mu, sigma, bias_sigma, a, b, c = weight
            if noise is None:
                x = x @ mu.T + bias
            else:
                eps_in, eps_out = noise[a:b], noise[b:c]
                noisy_weight = mu + sigma * np.outer(eps_out, eps_in)
                x = x @ noisy_weight.T + (bias + bias_sigma * eps_out)
    return x


def run_chain(layers: list[Layer], hot: np.ndarray) -> np.ndarray:
    """The chain on one-hot features given by their hot columns ``hot`` (batch, digits)."""
    _, weight, bias = layers[0]  # one-hot @ W is the sum of W's rows at the hot columns
    return run_layers(layers[1:], weight[hot].sum(axis=1) + bias)


class NumpyMirror(Generic[T]):
    """NumPy views of some parameters (``build()``), rebuilt when the parameters' storage changes.

    ``load_state_dict`` and optimizer steps write in place, so the views stay valid; a move to
    another device changes the storage and turns the mirror off (:meth:`get` gives None). The
    parameter objects are taken once: build a new mirror if a module's parameter is replaced
    by another ``Parameter``.
    """

    def __init__(self, parameters: Iterable[th.Tensor], build: Callable[[], T | None]) -> None:
        self.parameters = list(parameters)
        self.build = build
        self._key: tuple[int, ...] | None = None
        self._value: T | None = None

    @classmethod
    def of_chain(cls, *modules: nn.Module) -> NumpyMirror[list[Layer]]:
        """The mirror of :func:`numpy_chain` of ``modules``."""
        return cls([p for module in modules for p in module.parameters()],  # type: ignore[return-value]
                   lambda: numpy_chain(*modules))

    def get(self) -> T | None:
        """The views of the current parameters; None when they are not all on the CPU."""
        key = tuple(p.data_ptr() for p in self.parameters)
        if key != self._key:
            cpu = all(p.device.type == "cpu" for p in self.parameters)
            self._value, self._key = (self.build() if cpu else None), key
        return self._value
