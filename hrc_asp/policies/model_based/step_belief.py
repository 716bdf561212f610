"""The per-step time model: Bayesian regression of every step's measured time.

A cell's controller logs the clock after each task, so every step of an episode is one
observation (``time_signal = "step"``). Under eq. 18 the time of task ``a`` done after the set
``D``, with ``l`` the task done last, is

    y = base[a] + sum of C[k, a] over k in D + sum over attributes j of
        changed_j(l, a) * (w[j] + d[j][v_j(l), v_j(a)]) + start * [a is first] + noise,

with ``v_j`` each task's observed setup code of attribute ``j`` (the tool first), ``w[j]`` the
attribute's change weight shared by every change seen, ``d[j]`` its deviations per (from,
to) pair of values (a change matrix: an SOP's node attribute, assembly directions) and
``start`` whatever the first step pays beyond its task (a first tool pickup). In the
stochastic setting a task of deterministic time ``t`` takes ``N(t, (f t)^2)``; the noise is
modelled as relative with an unknown fraction ``f``: observation ``y`` has variance
``f^2 m^2``, where ``m`` is its task's mean time measured so far (known when the step is
learned, so the weights stay fixed and the statistics are sums).

Priors, in units of the first episode's mean step time (the regression runs in these units):

* ``base[a] ~ N(1, 10^2)``, ``start ~ N(0, 10^2)``, ``w[j] ~ N(0, change_std^2)``: broad;
* ``C[k, a] ~ N(0, tau^2 lambda_ka^2)`` and ``d[j][u, v] ~ N(0, tau^2 lambda^2)`` with
  ``lambda ~ C+(0, 1)``: the horseshoe, so most corrections and deviations shrink to nothing
  and the few the data demand stay (a derived product has about ``n / 4`` among ``n^2``
  pairs). A correction whose two orders are never both seen is confounded with the base time;
  the prior gives it to the base time;
* ``f^2 ~ InvGamma(1, noise^2)``: deterministic runs drive it towards its floor
  (:data:`MIN_NOISE_FRACTION`), the paper's stochastic one to about 0.1. A guess well above
  zero keeps the first draws wide, which is the exploration a deterministic run needs too.

Why this form: a step's time depends on ``n + 1`` weights of its own task and a few shared
ones, so ``n`` measured steps per episode pin down in a few episodes what the episode total
(one number per episode, ``n^2 / 2`` pair weights) needs hundreds for. An attribute with more
than :data:`MAX_DEVIATIONS` from-to pairs (a node per task) keeps its shared weight only.

Sampler: Gibbs, one sweep per draw, kept warm across episodes (Makalic and Schmidt's
auxiliary form of the horseshoe). Given the local scales and ``f``, every weight is normal
jointly; the task blocks ``(base[a], C[:, a])`` (each ``n + 1`` long) are independent given
the shared weights ``(start, w, d)``, so the joint precision is block-arrow shaped: the
shared weights are drawn from their marginal (the Schur complement of the blocks, batched
Cholesky factors) and then each block given them. Drawing the two jointly, not one given
the other, keeps the chain mixing when the noise is near zero. Then the local scales given
the weights, and ``f^2`` given the weighted residual (from the summed statistics). One
sweep costs ``n`` factorizations of ``(n + 1)^2`` matrices, about 50 ms at 111 tasks.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hrc_asp.policies.model_based.costs import StepCosts

#: The noise fraction's floor: keeps the posterior well conditioned on deterministic times.
MIN_NOISE_FRACTION = 1e-4
#: Prior standard deviation of a base time and of the first step's extra (mean step times).
BROAD_STD = 10.0
#: The most from-to deviations an attribute gets; one with more values keeps its shared
#: change weight only (its deviations would outnumber the corrections).
MAX_DEVIATIONS = 240
#: Bounds of a horseshoe's local variance (numerical guard; the prior is unbounded).
LOCAL_BOUNDS = (1e-8, 1e8)


def _inverse_gamma(rng: np.random.Generator, shape: float | np.ndarray,
                   rate: np.ndarray | float) -> np.ndarray:
    return np.asarray(rate) / rng.gamma(shape, size=np.shape(rate))


class StepTimeBelief:
    """The posterior over eq. 18's step costs from every measured step (see the module).

    :param values: each task's observed setup codes ``values[a, j]`` (the tool first).
    :param first_steps: the first episode's step times; their mean is the unit of the priors.
    :param correction_scale: the horseshoe's global scale ``tau``, in mean step times.
    :param change_std: prior std of an attribute's shared change weight, in mean step times.
    :param noise_std: prior guess of the noise fraction ``f``.
    :param spread: scale of a draw's deviation from the mean (1: Thompson sampling).
    """

    def __init__(self, values: np.ndarray, first_steps: Sequence[float], *,
                 correction_scale: float, change_std: float, noise_std: float,
                 spread: float = 1.0) -> None:
        self.values = np.asarray(values, dtype=np.int64).reshape(len(values), -1)
        n, m = self.values.shape
        self.n_tasks = n
        total = float(np.sum(first_steps))
        self.scale = total if total > 0 else 1.0
        self.unit = self.scale / max(len(first_steps), 1)
        self.tau2 = float(correction_scale) ** 2
        self.spread = float(spread)
        # the shared weights: start, one change weight per attribute, then deviations
        self._pairs: list[tuple[int, int, int]] = []  # (attribute, from code, to code)
        self._pair_index = []
        for j in range(m):
            codes = np.unique(self.values[:, j])
            index = np.full((codes.max() + 1,) * 2, -1, dtype=np.int64)
            if len(codes) * (len(codes) - 1) <= MAX_DEVIATIONS:
                for u in codes:
                    for v in codes:
                        if u != v:
                            index[u, v] = 1 + m + len(self._pairs)
                            self._pairs.append((j, int(u), int(v)))
            self._pair_index.append(index)
        self.n_shared = s = 1 + m + len(self._pairs)
        self._shared_variance = np.concatenate(
            [[BROAD_STD ** 2], np.full(m, float(change_std) ** 2)])
        # the summed statistics of the weighted regression (weights 1 / m^2, units of unit)
        self._xx = np.zeros((n, n + 1, n + 1))
        self._xz = np.zeros((n, n + 1, s))
        self._xy = np.zeros((n, n + 1))
        self._zz = np.zeros((s, s))
        self._zy = np.zeros(s)
        self._yy = 0.0
        self.count = 0
        self._sums = np.zeros(n)  # each task's measured times, summed, and how many
        self._seen = np.zeros(n)
        # the Gibbs chain's state: local variances (and their auxiliaries), noise fraction^2
        self._local = np.ones((n, n))  # C[k, a] as [a, k]
        self._local_aux = np.ones((n, n))
        self._dev_local = np.ones(len(self._pairs))
        self._dev_aux = np.ones(len(self._pairs))
        self.a0, self.b0 = 1.0, float(noise_std) ** 2
        self.noise = self.b0
        self._mean: StepCosts | None = None

    @property
    def noise_fraction(self) -> float:
        """The chain's current noise fraction ``f``."""
        return float(np.sqrt(self.noise))

    def _features(self, sequence: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        """Each step's task-block row ``[1, done]`` and shared row ``[first, changes...]``."""
        n = self.n_tasks
        order = np.asarray(sequence, dtype=np.int64)
        x = np.zeros((order.size, n + 1))
        x[:, 0] = 1.0
        z = np.zeros((order.size, self.n_shared))
        if order.size:
            z[0, 0] = 1.0
        for t in range(1, order.size):
            x[t, 1:] = x[t - 1, 1:]
            x[t, 1 + order[t - 1]] = 1.0
            held, needs = self.values[order[t - 1]], self.values[order[t]]
            for j in np.flatnonzero(held != needs):
                z[t, 1 + j] = 1.0
                index = self._pair_index[j]
                if held[j] < len(index) and needs[j] < len(index) and \
                        index[held[j], needs[j]] >= 0:
                    z[t, index[held[j], needs[j]]] = 1.0
        return x, z

    def learn(self, sequence: Sequence[int], step_times: Sequence[float]) -> None:
        """One finished episode: its actions and each step's measured time."""
        order = np.asarray(sequence, dtype=np.int64)
        y = np.asarray(step_times, dtype=float) / self.unit
        np.add.at(self._sums, order, y)
        np.add.at(self._seen, order, 1.0)
        level = np.maximum(self._sums[order] / self._seen[order], 1e-2)
        w = 1.0 / level ** 2
        x, z = self._features(order)
        self._xx[order] += w[:, None, None] * x[:, :, None] * x[:, None, :]
        self._xz[order] += w[:, None, None] * x[:, :, None] * z[:, None, :]
        self._xy[order] += (w * y)[:, None] * x
        self._zz += (z * w[:, None]).T @ z
        self._zy += z.T @ (w * y)
        self._yy += float(w @ (y * y))
        self.count += order.size
        self._mean = None

    def _draw(self, rng: np.random.Generator | None, spread: float
              ) -> tuple[np.ndarray, np.ndarray]:
        """Task blocks ``(n, n + 1)`` and shared weights ``(s,)`` at the chain's scales and
        noise: their mean (``rng`` None) or a joint draw, its deviation scaled by ``spread``."""
        n, s = self.n_tasks, self.n_shared
        noise = self.noise
        block_prior = np.empty((n, n + 1))
        block_prior[:, 0] = 1.0 / BROAD_STD ** 2
        block_prior[:, 1:] = 1.0 / (self.tau2 * self._local)
        block_prior[:, 1:][np.diag_indices(n)] = 1.0  # C[a, a] never applies
        precision = self._xx / noise
        diagonal = np.arange(n + 1)
        precision[:, diagonal, diagonal] += block_prior
        rhs = self._xy / noise
        rhs[:, 0] += block_prior[:, 0]  # the base time's prior mean is one step
        coupling = self._xz / noise
        columns = [coupling, rhs[:, :, None]]
        if rng is not None:  # P_a^-1 L_a e is a draw of N(0, P_a^-1)
            factor = np.linalg.cholesky(precision)
            columns.append(factor @ rng.standard_normal((n, n + 1, 1)))
        solved = np.linalg.solve(precision, np.concatenate(columns, axis=2))
        shared_prior = np.concatenate(
            [1.0 / self._shared_variance, 1.0 / (self.tau2 * self._dev_local)])
        schur = self._zz / noise + np.diag(shared_prior) - (
            np.swapaxes(coupling, 1, 2) @ solved[:, :, :s]).sum(axis=0)
        reduced = self._zy / noise - np.einsum("aik,ai->k", coupling, solved[:, :, s])
        schur = 0.5 * (schur + schur.T)
        columns = [reduced[:, None]]
        if rng is not None:
            columns.append(np.linalg.cholesky(schur) @ rng.standard_normal((s, 1)))
        shared_solved = np.linalg.solve(schur, np.concatenate(columns, axis=1))
        shared = shared_solved[:, 0]
        if rng is not None:
            shared = shared + spread * shared_solved[:, 1]
        blocks = solved[:, :, s] - solved[:, :, :s] @ shared
        if rng is not None:
            blocks = blocks + spread * solved[:, :, s + 1]
        return blocks, shared

    def _update_chain(self, rng: np.random.Generator, blocks: np.ndarray,
                      shared: np.ndarray) -> None:
        """The local scales given the weights, then the noise fraction given the residual."""
        m = self.values.shape[1]
        beta2 = blocks[:, 1:] ** 2
        self._local = np.clip(_inverse_gamma(rng, 1.0, 1.0 / self._local_aux
                                             + beta2 / (2 * self.tau2)), *LOCAL_BOUNDS)
        self._local_aux = _inverse_gamma(rng, 1.0, 1.0 + 1.0 / self._local)
        if self._pairs:
            dev2 = shared[1 + m:] ** 2
            self._dev_local = np.clip(_inverse_gamma(rng, 1.0, 1.0 / self._dev_aux
                                                     + dev2 / (2 * self.tau2)), *LOCAL_BOUNDS)
            self._dev_aux = _inverse_gamma(rng, 1.0, 1.0 + 1.0 / self._dev_local)
        residual = (self._yy - 2.0 * float(np.einsum("ai,ai->", blocks, self._xy))
                    - 2.0 * float(shared @ self._zy)
                    + float(np.einsum("ai,aij,aj->", blocks, self._xx, blocks))
                    + 2.0 * float(np.einsum("ai,aij,j->", blocks, self._xz, shared))
                    + float(shared @ self._zz @ shared))
        rate = self.b0 + 0.5 * max(residual, 0.0)
        self.noise = max(MIN_NOISE_FRACTION ** 2,
                         float(rate / rng.gamma(self.a0 + 0.5 * self.count)))

    def _costs(self, blocks: np.ndarray, shared: np.ndarray) -> StepCosts:
        """Weights (in units) as step costs (in time units)."""
        n, m = self.values.shape
        corrections = blocks[:, 1:].T.copy()
        corrections[np.diag_indices(n)] = 0.0
        transition = np.zeros((n + 1, n))
        for j in range(m):
            held, needs = self.values[:, j][:, None], self.values[:, j][None, :]
            transition[:n] += (held != needs) * shared[1 + j]
        for k, (j, u, v) in enumerate(self._pairs):
            rows, cols = self.values[:, j] == u, self.values[:, j] == v
            transition[:n][np.ix_(rows, cols)] += shared[1 + m + k]
        transition[n] = shared[0]
        return StepCosts(blocks[:, 0] * self.unit, corrections * self.unit,
                         transition * self.unit)

    def sample(self, rng: np.random.Generator) -> StepCosts:
        """Step costs drawn from the posterior: one Gibbs sweep, kept warm."""
        blocks, shared = self._draw(rng, self.spread)
        self._update_chain(rng, blocks, shared)
        self._mean = None
        return self._costs(blocks, shared)

    def mean(self) -> StepCosts:
        """The posterior mean's step costs (at the chain's scales and noise)."""
        if self._mean is None:
            self._mean = self._costs(*self._draw(None, 0.0))
        return self._mean

    def predict(self, sequence: Sequence[int]) -> float:
        return self.mean().sequence_time(sequence)

