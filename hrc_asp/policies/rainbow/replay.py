"""Proportional prioritized experience replay (Schaul et al. 2016) on a sum-tree.

Written here because Stable-Baselines3 (and sb3-contrib) has no prioritized replay buffer. The
buffer subclasses SB3's :class:`~stable_baselines3.common.buffers.NStepReplayBuffer`, so storage,
timeout handling and the n-step returns (computed at sampling time, stopping at an episode's end)
stay SB3's; only *which* transitions are drawn and how they are weighted is new:

* a transition ``i`` is drawn with probability ``P(i) = p_i^alpha / sum_k p_k^alpha``;
* new transitions get the largest priority seen so far, so each is replayed at least once soon;
* after a gradient step the learner sets ``p_i = |loss_i| + epsilon`` (Rainbow: the KL loss);
* importance-sampling weights ``w_i = (N P(i))^-beta / max_j w_j`` (max over the batch) correct
  the bias; the learner anneals ``beta`` to 1 over training.

With ``n_steps=1`` it is the one-step buffer (``discounts`` is then just ``gamma``). It needs a
single environment (``n_envs=1``, what the trainers here use): SB3's n-step sampler draws the
environment index at random, which would decouple a priority from its transition.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import NStepReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize

from hrc_asp.errors import ConfigurationError


class SumTree:
    """Priorities in a binary tree whose inner nodes hold the sums of their children.

    Leaves ``0..capacity-1``; the tree is an array of ``2 * size`` floats (``size`` the next power
    of two), root at 1, children of node ``k`` at ``2k`` and ``2k + 1``. Updates and prefix-sum
    searches cost ``O(log capacity)`` and are vectorized over a batch of leaves.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ConfigurationError(f"capacity must be positive, got {capacity}")
        self.capacity = int(capacity)
        self.size = 1 << max(0, (self.capacity - 1).bit_length())
        self.depth = self.size.bit_length() - 1
        self.tree = np.zeros(2 * self.size, dtype=np.float64)

    @property
    def total(self) -> float:
        """The sum of every priority."""
        return float(self.tree[1])

    def __getitem__(self, leaves: Any) -> np.ndarray:
        return self.tree[self.size + np.asarray(leaves, dtype=np.int64)]

    def update(self, leaves: Any, priorities: Any) -> None:
        """Set the priorities of ``leaves`` (a repeated leaf keeps its last priority)."""
        leaves = np.atleast_1d(np.asarray(leaves, dtype=np.int64))
        priorities = np.broadcast_to(np.asarray(priorities, dtype=np.float64), leaves.shape)
        if leaves.size == 0:
            return
        if leaves.min() < 0 or leaves.max() >= self.capacity:
            raise IndexError(f"leaf out of range 0..{self.capacity - 1}")
        if (priorities < 0).any() or not np.isfinite(priorities).all():
            raise ValueError("priorities must be finite and >= 0")  # a diverged loss: a bug
        tree = self.tree
        if leaves.size == 1:  # one new transition per environment step: a plain loop is faster
            node = self.size + int(leaves[0])
            tree[node] = priorities[0]
            node >>= 1
            while node:
                tree[node] = tree[2 * node] + tree[2 * node + 1]
                node >>= 1
            return
        nodes = self.size + leaves
        tree[nodes] = priorities
        for _ in range(self.depth):
            # A repeated parent is recomputed from the same (already updated) children.
            nodes >>= 1
            tree[nodes] = tree[2 * nodes] + tree[2 * nodes + 1]

    def find_prefix_sum(self, values: Any) -> np.ndarray:
        """For each value ``v`` in ``[0, total)``: the leaf ``i`` with
        ``sum(p[:i]) <= v < sum(p[:i + 1])`` (so leaf ``i`` is hit with probability ``p_i/total``).
        """
        values = np.array(values, dtype=np.float64, ndmin=1)
        nodes = np.ones(values.shape, dtype=np.int64)
        for _ in range(self.depth):
            left = 2 * nodes
            left_sum = self.tree[left]
            right = values >= left_sum
            values = np.where(right, values - left_sum, values)
            nodes = left + right
        # Rounding can step past the last positive leaf; stay inside the stored leaves.
        return np.minimum(nodes - self.size, self.capacity - 1)


def importance_weights(probabilities: np.ndarray, n: int, beta: float) -> np.ndarray:
    """``w_i = (n P(i))^-beta``, divided by the batch's largest weight (so all are <= 1)."""
    weights = (n * np.asarray(probabilities, dtype=np.float64)) ** (-beta)
    return weights / weights.max()


class PrioritizedSamples(NamedTuple):
    """A prioritized batch: SB3's samples, the buffer indices drawn and their IS weights."""

    samples: ReplayBufferSamples
    indices: np.ndarray
    weights: th.Tensor


class PrioritizedReplayBuffer(NStepReplayBuffer):
    """SB3's n-step replay buffer, sampled in proportion to priority (sum-tree).

    :param alpha: how strongly priorities shape sampling (0 = uniform)
    :param epsilon: added to every priority so that no transition becomes unreachable
    :param n_steps: n-step return length (1 = one-step targets)
    :param gamma: discount for the n-step returns
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        n_steps: int = 1,
        gamma: float = 0.99,
        alpha: float = 0.5,
        epsilon: float = 1e-6,
    ) -> None:
        if n_envs != 1:
            raise ConfigurationError(f"PrioritizedReplayBuffer needs a single environment, got "
                                     f"n_envs={n_envs}")
        if alpha < 0:
            raise ConfigurationError(f"alpha must be >= 0, got {alpha}")
        super().__init__(buffer_size, observation_space, action_space, device=device,
                         n_envs=n_envs, optimize_memory_usage=optimize_memory_usage,
                         handle_timeout_termination=handle_timeout_termination,
                         n_steps=n_steps, gamma=gamma)
        self.alpha = float(alpha)
        self.epsilon = float(epsilon)
        self.tree = SumTree(self.buffer_size)
        self.max_priority = 1.0  # largest p seen (before the power alpha)

    def add(self, obs: np.ndarray, next_obs: np.ndarray, action: np.ndarray, reward: np.ndarray,
            done: np.ndarray, infos: list[dict[str, Any]]) -> None:
        index = self.pos
        super().add(obs, next_obs, action, reward, done, infos)
        self.tree.update(index, self.max_priority ** self.alpha)

    def sample_indices(self, batch_size: int) -> np.ndarray:
        """Stratified proportional sampling: one draw in each of ``batch_size`` equal slices of
        the total priority."""
        total = self.tree.total
        edges = (np.arange(batch_size) + np.random.random(batch_size)) * (total / batch_size)
        return np.minimum(self.tree.find_prefix_sum(edges), self.size() - 1)

    def sample_prioritized(self, batch_size: int, beta: float,
                           env: VecNormalize | None = None) -> PrioritizedSamples:
        """A prioritized batch with its importance weights for exponent ``beta``."""
        indices = self.sample_indices(batch_size)
        probabilities = self.tree[indices] / self.tree.total
        weights = importance_weights(probabilities, self.size(), beta)
        samples = self._get_samples(indices, env=env)
        return PrioritizedSamples(samples, indices,
                                  th.as_tensor(weights, dtype=th.float32, device=self.device))

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> ReplayBufferSamples:
        """A batch drawn by priority (no weights: see :meth:`sample_prioritized`)."""
        return self._get_samples(self.sample_indices(batch_size), env=env)

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Set ``p_i = |priority_i| + epsilon`` for the drawn transitions."""
        priorities = np.abs(np.asarray(priorities, dtype=np.float64)) + self.epsilon
        self.tree.update(indices, priorities ** self.alpha)
        self.max_priority = max(self.max_priority, float(priorities.max()))
