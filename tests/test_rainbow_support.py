"""Rainbow's C51 support covers the n-step returns the agent stores (penalties included)."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from hrc_asp.policies import get_learner
from hrc_asp.policies.rainbow import Rainbow, RainbowMasked, n_step_return_bounds

th.set_num_threads(1)


def lowest_unmasked_return(n_steps: int, gamma: float, penalty: float = -1.0) -> float:
    """An invalid action at every step of the window (the lowest reward the env gives)."""
    return penalty * sum(gamma**k for k in range(n_steps))


@pytest.mark.parametrize("name", ["rainbow", "rainbow-masked"])
def test_the_study_support_covers_the_n_step_returns(name):
    hp = get_learner(name).defaults
    low = -1.0 if name == "rainbow-masked" else lowest_unmasked_return(hp["n_steps"],
                                                                        hp["gamma"])
    assert hp["v_min"] <= low, (hp["v_min"], low)
    assert hp["v_max"] >= 1.0  # the assembly's reward (eq. 16) is at most 1 but for new records
    assert n_step_return_bounds(hp["n_steps"], hp["gamma"],
                                None if name == "rainbow-masked" else -1.0) == \
        pytest.approx((low, 1.0))


def test_buffered_n_step_returns_lie_in_the_support():
    """A short unmasked run (mostly random actions, many penalties): nothing is clipped."""
    result = Rainbow("airplane", learning_starts=2000, buffer_size=4000, net_arch=[16],
                     head_arch=[16]).learn(60)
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
        Rainbow("airplane", v_min=-2.0, n_steps=8, gamma=0.99).learn(2)
    with pytest.raises(ValueError, match=r"v_max = 0\.5"):
        RainbowMasked("airplane", v_min=-2.0, v_max=0.5).learn(2)
    # without C51 there is no support to check
    Rainbow("airplane", v_min=-2.0, distributional=False, learning_starts=10).learn(2)
