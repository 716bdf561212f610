"""Rainbow's C51 support covers the n-step returns the agent stores (penalties included)."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from hrc_asp.envs import AssemblySequenceEnv
from hrc_asp.policies import get_algorithm
from hrc_asp.policies.rainbow import (
    n_step_return_bounds,
    rainbow_hyperparameters,
    train_rainbow,
    train_rainbow_masked,
)

th.set_num_threads(1)


def lowest_unmasked_return(n_steps: int, gamma: float, penalty: float = -1.0) -> float:
    """An invalid action at every step of the window (the lowest reward the env gives)."""
    return penalty * sum(gamma**k for k in range(n_steps))


@pytest.mark.parametrize("name", ["rainbow", "rainbow-masked"])
def test_the_study_support_covers_the_n_step_returns(name):
    hp = rainbow_hyperparameters(get_algorithm(name).hyperparameters())
    low = -1.0 if name == "rainbow-masked" else lowest_unmasked_return(hp["n_steps"],
                                                                        hp["gamma"])
    assert hp["v_min"] <= low, (hp["v_min"], low)
    assert hp["v_max"] >= 1.0  # the assembly's reward (eq. 16) is at most 1 but for new records
    assert n_step_return_bounds(hp["n_steps"], hp["gamma"],
                                None if name == "rainbow-masked" else -1.0) == \
        pytest.approx((low, 1.0))


def test_the_default_support_covers_the_unmasked_n_step_returns():
    hp = rainbow_hyperparameters()
    assert hp["v_min"] <= lowest_unmasked_return(hp["n_steps"], hp["gamma"])


def test_buffered_n_step_returns_lie_in_the_support():
    """A short unmasked run (mostly random actions, many penalties): nothing is clipped."""
    hp = {**get_algorithm("rainbow").hyperparameters(), "learning_starts": 2000,
          "buffer_size": 4000, "net_arch": [16], "head_arch": [16]}
    result = train_rainbow(lambda: AssemblySequenceEnv(invalid_action="penalize"), 0, 60, hp)
    model = result.policy.model
    buffer = model.replay_buffer
    size = buffer.buffer_size if buffer.full else buffer.pos
    returns = buffer._get_samples(np.arange(size)).rewards.numpy().reshape(-1)
    support = model.q_net.support.numpy()
    assert returns.min() < -2.0  # windows with several penalties are there
    outside = (returns < support[0]) | (returns > support[-1])
    # The bound takes the assembly's reward as [-1, 1]; only the normalizer's first episodes
    # (a new record or a new worst while its range is small) can leave it, rarely.
    assert outside.mean() <= 0.01, f"{outside.mean():.1%} of the n-step returns are clipped"


def test_a_support_too_narrow_for_the_penalties_is_refused():
    with pytest.raises(ValueError, match=r"v_min = -2\.0, .* -7\.7"):
        train_rainbow(lambda: AssemblySequenceEnv(invalid_action="penalize"), 0, 2,
                      {"v_min": -2.0, "n_steps": 8, "gamma": 0.99})
    with pytest.raises(ValueError, match=r"v_max = 0\.5"):
        train_rainbow_masked(lambda: AssemblySequenceEnv(invalid_action="raise"), 0, 2,
                             {"v_min": -2.0, "v_max": 0.5})
    # without C51 there is no support to check
    train_rainbow(lambda: AssemblySequenceEnv(invalid_action="penalize"), 0, 2,
                  {"v_min": -2.0, "distributional": False, "learning_starts": 10})
