"""Valid-action masks computed from observations, for learners whose buffers store no masks.

In the assembly MDP the observation fixes the mask by the open-task rule: a task is open (a
valid action) when it is not done and all its prerequisites are done. An observation
``[done digits..., tool]`` holds the done bits, so the rule applied to observation vectors is:
task ``i`` is valid when its digit is 0 and every task it waits for has digit 1.
:func:`valid_action_mask` applies it in NumPy, :class:`ObservationMask` in PyTorch (inside a
network, on batches). Computing the mask from the observation lets DQN-style learners mask
greedy selection, exploration *and* the target's max over next actions without changing
Stable-Baselines3's replay buffers.
"""

from __future__ import annotations

import numpy as np
import torch as th

from hrc_asp.problem.graph import open_matrix
from hrc_asp.problem.model import AssemblyProblem

#: Q-value given to invalid actions: low enough never to be chosen, finite so that a terminal
#: next state (no valid action) times ``1 - done`` is 0, not NaN.
INVALID_Q = -1e8


def prerequisite_matrix(problem: AssemblyProblem) -> np.ndarray:
    """``P[i, k] = 1`` when task ``i`` waits for task ``k`` (action indices), float32."""
    n = problem.n_tasks
    matrix = np.zeros((n, n), dtype=np.float32)
    for i, mask in enumerate(problem.prerequisite_masks):
        for k in range(n):
            if mask >> k & 1:
                matrix[i, k] = 1.0
    return matrix


def valid_action_mask(observation: np.ndarray, prerequisites: np.ndarray) -> np.ndarray:
    """The open-task rule on observation vectors, in NumPy: boolean valid-action masks.

    A task is open when it is not done and all its prerequisites are done.

    :param observation: observations ``(..., n_tasks + extra)`` whose first ``n_tasks`` digits
        are the done bits (``[done digits..., tool]``)
    :param prerequisites: :func:`prerequisite_matrix` of the problem, ``(n_tasks, n_tasks)``
    :return: ``(..., n_tasks)`` booleans, True where the task is open
    """
    return open_matrix(np.asarray(observation)[..., : prerequisites.shape[0]], prerequisites)


class ObservationMask(th.nn.Module):
    """The open-task rule on a batch of observations, in PyTorch: boolean valid-action masks.

    The same rule as :func:`valid_action_mask` (a task is open when it is not done and all its
    prerequisites are done), as a module whose buffer holds the prerequisite matrix, so that it
    moves with the network and runs on its batches (``[done digits..., tool]``).
    """

    def __init__(self, prerequisites: np.ndarray | list[list[float]]) -> None:
        super().__init__()
        matrix = th.as_tensor(np.asarray(prerequisites, dtype=np.float32))
        self.n_tasks = matrix.shape[0]
        self.register_buffer("prerequisites", matrix)

    def forward(self, observation: th.Tensor) -> th.Tensor:
        done = observation[..., : self.n_tasks].float()
        missing = (1.0 - done) @ self.prerequisites.T  # prerequisites not yet done, per task
        return (done < 0.5) & (missing < 0.5)


def mask_q_values(q_values: th.Tensor, mask: th.Tensor) -> th.Tensor:
    """Q-values with invalid actions set to :data:`INVALID_Q`."""
    return th.where(mask, q_values, th.full_like(q_values, INVALID_Q))


def sample_valid_actions(mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One uniformly random valid action per row of a boolean mask (all-false rows give 0)."""
    mask = np.atleast_2d(mask)
    counts = mask.sum(axis=1)
    picks = np.floor(rng.random(mask.shape[0]) * np.maximum(counts, 1)).astype(np.int64)
    cumulative = np.cumsum(mask, axis=1)
    return np.argmax(cumulative > picks[:, None], axis=1)
