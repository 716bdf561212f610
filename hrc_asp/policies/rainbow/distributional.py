"""Distributional RL (C51, Bellemare et al. 2017): the support, its projection and its size.

The return distribution of an action is a categorical distribution over ``K`` atoms evenly
spaced from ``v_min`` to ``v_max`` (:func:`atom_support`); a target ``r + discount * Z'`` is
projected back onto them (:func:`categorical_projection`). C51 clips every target to the
support, so :func:`check_support` refuses one too narrow for the assembly MDP's n-step returns
(:func:`n_step_return_bounds`).
"""

from __future__ import annotations

from typing import Any

import torch as th

from hrc_asp.errors import ConfigurationError


def atom_support(v_min: float, v_max: float, n_atoms: int) -> th.Tensor:
    """The ``n_atoms`` atoms of C51's support, evenly spaced from ``v_min`` to ``v_max``."""
    return th.linspace(v_min, v_max, n_atoms)


def categorical_projection(next_probs: th.Tensor, rewards: th.Tensor, discounts: th.Tensor,
                           support: th.Tensor) -> th.Tensor:
    """C51's target: the distribution of ``r + discount * Z'`` projected onto ``support``.

    ``next_probs`` ``(B, K)`` are the probabilities of the next state's chosen action over the
    ``K`` atoms of ``support`` (evenly spaced from ``v_min`` to ``v_max``); ``rewards`` and
    ``discounts`` are ``(B,)`` (``discounts`` = ``gamma^n (1 - done)``). Each shifted atom
    ``Tz = clip(r + d z, v_min, v_max)`` sits at fractional index ``b = (Tz - v_min) / dz`` and
    splits its probability between its neighbours ``floor(b)`` and ``ceil(b)`` in proportion to
    closeness (all of it to ``b`` when ``b`` is an integer).
    """
    n_atoms = support.shape[0]
    v_min, v_max = float(support[0]), float(support[-1])
    delta = (v_max - v_min) / (n_atoms - 1)
    shifted = (rewards.reshape(-1, 1) + discounts.reshape(-1, 1) * support.reshape(1, -1))
    position = (shifted.clamp(v_min, v_max) - v_min) / delta
    lower = position.floor().clamp(0, n_atoms - 1)
    upper = position.ceil().clamp(0, n_atoms - 1)
    to_lower = next_probs * (upper - position + (lower == upper).to(position.dtype))
    to_upper = next_probs * (position - lower)
    projected = th.zeros_like(next_probs)
    projected.scatter_add_(1, lower.long(), to_lower)
    projected.scatter_add_(1, upper.long(), to_upper)
    return projected


def n_step_return_bounds(n_steps: int, gamma: float,
                         invalid_penalty: float | None = None) -> tuple[float, float]:
    """The usual range of the ``n_steps``-step returns of the assembly MDP, for sizing C51's
    support.

    The assembly's own reward (eq. 16) comes once, when it ends, and lies in [-1, 1] except
    while the normalizer's range is still growing: a new record time scores above 1 and a new
    worst below 0, by a margin eq. 16 does not bound, so those rare returns are clipped.
    With ``invalid_penalty`` (an unmasked agent, invalid actions penalized
    and the episode going on) every step of the window can be an invalid action, so the
    return reaches ``min(invalid_penalty, -1) * sum_{k<n} gamma^k``. These bound the n rewards
    only: the target adds ``gamma^n`` times the next state's value, which a longer run of
    invalid actions pushes below them too (clipped to ``v_min``, so such runs look alike).
    """
    if invalid_penalty is None:
        return -1.0, 1.0
    horizon = sum(gamma**k for k in range(n_steps))
    return min(invalid_penalty, -1.0) * horizon, max(invalid_penalty, 0.0) * horizon + 1.0


def check_support(name: str, hp: dict[str, Any], invalid_penalty: float | None,
                  n_steps: int) -> None:
    """Refuse a C51 support that cannot hold the n-step returns: C51 clips every target to it,
    and returns below ``v_min`` would all look alike (:class:`ConfigurationError`)."""
    low, high = n_step_return_bounds(n_steps, float(hp["gamma"]), invalid_penalty)
    v_min, v_max = float(hp["v_min"]), float(hp["v_max"])
    if v_min > low or v_max < high:
        penalty = "" if invalid_penalty is None else f", invalid_penalty {invalid_penalty:g}"
        raise ConfigurationError(
            f"{name}: the C51 support v_min = {v_min!r}, v_max = {v_max!r} cannot hold the "
            f"n-step returns, which reach {low:.4g} .. {high:.4g} (n_steps {n_steps}, gamma "
            f"{float(hp['gamma']):g}{penalty}); set v_min <= {low:.4g} and v_max >= {high:.4g}")
