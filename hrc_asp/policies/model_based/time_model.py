"""The paper-faithful time model: Bayesian linear regression of each episode's total time.

It reads only what the paper's reward reads, the total time at the end of an episode
(``time_signal = "episode"``); :class:`EpisodeTimeBelief` reports it as step costs.


Under eq. 17-18 a finished sequence takes the sum of its base times (a constant), plus, for
every pair of tasks, the correction of whichever of the two came first, plus one tool-change
time per change of tool. So the total time is linear in the features

    phi(S) = [1, x_ab for every pair a < b (1 when a came before b), number of tool changes]

(the first pickup happens in every sequence, so the constant holds it), followed, where the
observation shows setup attributes beside the tool, by each one's number of changes (a change
matrix makes such a weight the mean cost of the changes met). The weights get an
independent normal prior and the noise variance an inverse-gamma one; each episode's measured
total updates them, and :meth:`TimeModel.sample` draws weights for Thompson sampling by one
Gibbs sweep (noise given weights, weights given noise). Deterministic times drive the noise
towards zero; stochastic ones keep it, which widens the weights' posterior.

The weights' posterior is a ``d x d`` system, ``d = 2 + N (N - 1) / 2`` (1 772 for 60 tasks,
44 852 for 300). Above :data:`MAX_PRIMAL_TASKS` tasks it is not formed: the same posterior is
worked in the space of the episodes seen (``m x m``, Woodbury's identity), and a draw is
Matheron's rule, a prior draw corrected by the data (the same distribution, other numbers than
the ``d x d`` form would draw).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from hrc_asp.policies.model_based.costs import StepCosts, transition_matrix

#: The most tasks whose posterior is solved as a ``d x d`` system; larger problems are solved
#: in the episodes' space (see the module docstring).
MAX_PRIMAL_TASKS = 64


def n_features(n_tasks: int, n_setups: int = 0) -> int:
    """The length of :func:`features` for ``n_tasks`` tasks and ``n_setups`` attributes beside
    the tool."""
    return 2 + n_tasks * (n_tasks - 1) // 2 + n_setups


def features(sequence: Sequence[int], tools: np.ndarray,
             setups: np.ndarray | None = None) -> np.ndarray:
    """``phi(S)`` of a finished sequence of actions, with ``tools[a]`` the tool of task ``a``
    and ``setups[a, j]`` its value of the ``j``-th attribute beside the tool (if any)."""
    n = len(tools)
    position = np.empty(n, dtype=np.int64)
    position[np.asarray(sequence, dtype=np.int64)] = np.arange(len(sequence))
    upper_a, upper_b = np.triu_indices(n, 1)
    used = [int(tools[a]) for a in sequence]
    changes = sum(1 for x, y in itertools.pairwise(used) if x != y)
    parts = [[1.0], (position[upper_a] < position[upper_b]).astype(float), [float(changes)]]
    if setups is not None and setups.shape[1]:
        held = setups[np.asarray(sequence, dtype=np.int64)]
        parts.append((held[1:] != held[:-1]).sum(axis=0).astype(float))
    return np.concatenate(parts)


class TimeModel:
    """The posterior over time weights and noise, from episode totals in units of ``scale``.

    :param scale: the time unit (the first episode's time): priors are relative to it.
    :param pair_std: prior standard deviation of one pair's weight, in units of ``scale``.
    :param change_std: prior standard deviation of the tool-change weight (and of each
        ``n_setups`` attribute's beside it).
    :param noise_std: prior guess of the noise standard deviation (inverse-gamma with 1 degree
        of freedom around it); ``min_noise_std`` keeps the weights' posterior well conditioned.
    """

    def __init__(self, n_tasks: int, scale: float, *, pair_std: float, change_std: float,
                 noise_std: float, min_noise_std: float = 1e-4, n_setups: int = 0) -> None:
        d = n_features(n_tasks, n_setups)
        self.n_tasks = n_tasks
        self.scale = float(scale) if scale > 0 else 1.0
        self.prior_mean = np.zeros(d)
        self.prior_mean[0] = 1.0
        variance = np.full(d, float(pair_std) ** 2)
        variance[0] = 1.0
        variance[d - 1 - n_setups:] = float(change_std) ** 2  # the tool's and the others'
        self.prior_precision = 1.0 / variance
        self.a0, self.b0 = 1.0, float(noise_std) ** 2
        self.min_noise = float(min_noise_std) ** 2
        #: Whether the posterior is solved as a ``d x d`` system (else in the episodes' space).
        self.primal = n_tasks <= MAX_PRIMAL_TASKS
        if self.primal:
            self.xtx = np.zeros((d, d))
            self.xty = np.zeros(d)
        else:
            self._variance = variance
            self._rows: list[np.ndarray] = []  # each episode's features (float32: exact ints)
            self._ys: list[float] = []
            self._gram = np.zeros((0, 0))  # X V X^T over the episodes so far
        self.yty = 0.0
        self.count = 0
        self.noise = self.b0  # the current noise variance of the Gibbs chain
        self._last: np.ndarray | None = None  # and its current weights

    def update(self, phi: np.ndarray, time: float) -> None:
        """Add one finished episode: its features and its measured total time."""
        y = float(time) / self.scale
        if self.primal:
            self.xtx += np.outer(phi, phi)
            self.xty += phi * y
        else:
            row = np.asarray(phi, dtype=np.float64)
            cross = np.array([float(r @ (self._variance * row)) for r in self._rows])
            m = len(self._rows)
            gram = np.empty((m + 1, m + 1))
            gram[:m, :m], gram[:m, m], gram[m, :m] = self._gram, cross, cross
            gram[m, m] = float(row @ (self._variance * row))
            self._gram = gram
            self._rows.append(row.astype(np.float32))
            self._ys.append(y)
        self.yty += y * y
        self.count += 1

    def _times(self, w: np.ndarray) -> np.ndarray:
        """``X w``: each episode's predicted time (in units of ``scale``)."""
        return np.array([float(r @ w) for r in self._rows])

    def _correction(self, residual: np.ndarray, noise: float) -> np.ndarray:
        """``V X^T (X V X^T + noise I)^-1 residual``: the data's pull on a weight vector."""
        system = self._gram + noise * np.eye(len(self._rows))
        solved = np.linalg.solve(system, residual)
        pull = np.zeros(self.prior_mean.size)
        for r, c in zip(self._rows, solved, strict=True):
            pull += c * r
        return self._variance * pull

    def _posterior(self, noise: float) -> tuple[np.ndarray, np.ndarray]:
        """Mean and Cholesky factor of the weights' precision, given the noise variance."""
        precision = self.xtx / noise
        precision[np.diag_indices_from(precision)] += self.prior_precision
        factor = np.linalg.cholesky(precision)
        rhs = self.prior_precision * self.prior_mean + self.xty / noise
        mean = np.linalg.solve(factor.T, np.linalg.solve(factor, rhs))
        return mean, factor

    def _residual(self, w: np.ndarray) -> float:
        if not self.primal:
            return float(np.sum((np.asarray(self._ys) - self._times(w)) ** 2))
        return max(0.0, self.yty - 2.0 * float(w @ self.xty) + float(w @ self.xtx @ w))

    def mean(self) -> np.ndarray:
        """The posterior mean of the weights (at the chain's noise), in time units."""
        if not self.primal:
            return self._dual_mean(self.noise) * self.scale
        return self._posterior(self.noise)[0] * self.scale

    def sample(self, rng: np.random.Generator, spread: float = 1.0) -> np.ndarray:
        """Weights drawn from the posterior, in time units: one Gibbs sweep, the noise given
        the chain's previous weights, then the weights given the noise (their deviation from
        the mean scaled by ``spread``; 1 is the posterior itself)."""
        previous = self.prior_mean if self._last is None else self._last
        shape = self.a0 + 0.5 * self.count
        rate = self.b0 + 0.5 * self._residual(previous)
        self.noise = max(self.min_noise, rate / rng.gamma(shape))
        if not self.primal:
            self._last = self._dual_draw(rng, spread)
            return self._last * self.scale
        mean, factor = self._posterior(self.noise)
        self._last = mean + spread * np.linalg.solve(factor.T, rng.standard_normal(mean.size))
        return self._last * self.scale

    def _dual_mean(self, noise: float) -> np.ndarray:
        """The posterior mean, worked in the episodes' space."""
        residual = np.asarray(self._ys) - self._times(self.prior_mean)
        return self.prior_mean + self._correction(residual, noise)

    def _dual_draw(self, rng: np.random.Generator, spread: float) -> np.ndarray:
        """A posterior draw by Matheron's rule at the chain's noise, its deviation from the
        mean scaled by ``spread``."""
        noise = self.noise
        prior = np.sqrt(self._variance) * rng.standard_normal(self.prior_mean.size)
        errors = np.sqrt(noise) * rng.standard_normal(len(self._rows))
        deviation = prior - self._correction(self._times(prior) + errors, noise)
        return self._dual_mean(noise) + spread * deviation


class EpisodeTimeBelief:
    """:class:`TimeModel` behind the :class:`~hrc_asp.policies.model_based.costs.TimeBelief`
    interface: it learns from each episode's total only, whatever step times it is given.

    :param values: each task's setup codes ``values[a, j]`` (the tool first), as observed.
    :param first_time: the first episode's total time, the unit of the priors.
    :param spread: scale of a draw's deviation from the mean (1: Thompson sampling).
    """

    def __init__(self, values: np.ndarray, first_time: float, *, pair_std: float,
                 change_std: float, noise_std: float, spread: float = 1.0) -> None:
        self.spread = float(spread)
        self.values = np.asarray(values, dtype=np.int64)
        self.n_tasks = n = len(self.values)
        setups = self.values[:, 1:] if self.values.shape[1] > 1 else None
        self._setups = setups
        self.model = TimeModel(n, first_time, pair_std=pair_std, change_std=change_std,
                               noise_std=noise_std,
                               n_setups=0 if setups is None else setups.shape[1])
        self.scale = self.model.scale

    def _features(self, sequence: Sequence[int]) -> np.ndarray:
        return features(sequence, self.values[:, 0], self._setups)

    def learn(self, sequence: Sequence[int], step_times: Sequence[float]) -> None:
        self.model.update(self._features(sequence), float(np.sum(step_times)))

    def costs(self, weights: np.ndarray) -> StepCosts:
        """The weights as step costs: the constant shared out over the tasks, each pair's
        weight as the later task's correction, the change weights as transitions."""
        n = self.n_tasks
        corrections = np.zeros((n, n))
        upper_a, upper_b = np.triu_indices(n, 1)
        pairs = n * (n - 1) // 2
        corrections[upper_a, upper_b] = weights[1:1 + pairs]
        change = np.asarray(weights[1 + pairs:], dtype=float)
        return StepCosts(np.full(n, float(weights[0]) / n), corrections,
                         transition_matrix(self.values, change))

    def sample(self, rng: np.random.Generator) -> StepCosts:
        return self.costs(self.model.sample(rng, self.spread))

    def mean(self) -> StepCosts:
        return self.costs(self.model.mean())

    def predict(self, sequence: Sequence[int]) -> float:
        return float(self.model.mean() @ self._features(sequence))
