"""The per-step time model: it recovers eq. 18's step costs from each step's measured time,
shares change costs, estimates the noise, and makes the learner faster on larger problems."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hrc_asp import generate, solve
from hrc_asp.envs.assembly_sequence import AssemblySequenceEnv
from hrc_asp.errors import ConfigurationError
from hrc_asp.policies.model_based import ModelBased
from hrc_asp.policies.model_based.costs import StepCosts
from hrc_asp.policies.model_based.learner import TIME_SIGNALS
from hrc_asp.policies.model_based.step_belief import StepTimeBelief

PRIORS = {"correction_scale": 0.1, "change_std": 1.0, "noise_std": 0.001}


def small_problem() -> tuple[StepCosts, np.ndarray]:
    """4 tasks: base times 3, 5, 2, 4; task 2 takes 1.5 longer once task 0 is done, task 1
    one less once task 3 is; tools 1, 2, 1, 2 and a tool change takes 2."""
    values = np.array([[1], [2], [1], [2]])
    corrections = np.zeros((4, 4))
    corrections[0, 2], corrections[3, 1] = 1.5, -1.0
    transition = np.zeros((5, 4))
    transition[:4] = (values[:, 0][:, None] != values[:, 0][None, :]) * 2.0
    return StepCosts(np.array([3.0, 5.0, 2.0, 4.0]), corrections, transition), values


def trained(truth: StepCosts, values: np.ndarray, sequences: list, *, noise: float = 0.0,
            sweeps: int = 1, seed: int = 0) -> StepTimeBelief:
    rng = np.random.default_rng(seed)
    belief = None
    for sequence in sequences:
        times = truth.step_times(sequence)
        times = times + noise * times * rng.standard_normal(times.size)
        if belief is None:
            belief = StepTimeBelief(values, times, **PRIORS)
        belief.learn(sequence, times)
        for _ in range(sweeps):
            belief.sample(rng)
    assert belief is not None
    return belief


def test_the_posterior_mean_recovers_the_step_times_of_a_small_problem():
    truth, values = small_problem()
    orders = list(itertools.permutations(range(4)))
    belief = trained(truth, values, orders[::2], sweeps=3)
    mean = belief.mean()
    assert mean.base == pytest.approx([3.0, 5.0, 2.0, 4.0], abs=0.01)
    assert mean.corrections[0, 2] == pytest.approx(1.5, abs=0.01)
    assert mean.corrections[3, 1] == pytest.approx(-1.0, abs=0.01)
    others = np.ones((4, 4), dtype=bool)
    others[0, 2] = others[3, 1] = False
    assert np.abs(mean.corrections[others]).max() < 0.01  # the sparse prior keeps them at 0
    for order in orders:  # the orders it never saw too
        assert mean.step_times(order) == pytest.approx(truth.step_times(order), abs=0.02)


def test_a_shared_change_weight_is_learned_from_changes_on_different_tasks():
    # 6 tasks, tools 1 2 1 2 1 2, each change 3; the changes seen are 0->1 and 2->3 and 4->5
    # only, yet every other change is predicted to take 3 as well
    values = np.array([[1], [2], [1], [2], [1], [2]])
    transition = np.zeros((7, 6))
    transition[:6] = (values[:, 0][:, None] != values[:, 0][None, :]) * 3.0
    truth = StepCosts(np.array([2.0, 4.0, 3.0, 5.0, 6.0, 1.0]), np.zeros((6, 6)), transition)
    sequences = [[0, 1, 2, 3, 4, 5], [0, 2, 4, 1, 3, 5], [4, 5, 2, 3, 0, 1],
                 [2, 0, 4, 3, 1, 5]]
    mean = trained(truth, values, sequences, sweeps=3).mean()
    assert mean.transition[5, 0] == pytest.approx(3.0, abs=0.02)  # never seen 5 -> 0
    assert mean.transition[3, 4] == pytest.approx(3.0, abs=0.02)
    assert mean.transition[1, 3] == pytest.approx(0.0, abs=0.02)  # same tool
    assert mean.base == pytest.approx(truth.base, abs=0.02)


def test_the_noise_fraction_is_estimated_near_a_tenth_on_stochastic_data():
    truth, values = small_problem()
    rng = np.random.default_rng(1)
    orders = [list(rng.permutation(4)) for _ in range(150)]
    noisy = trained(truth, values, orders, noise=0.1)
    assert 0.085 <= noisy.noise_fraction <= 0.115
    exact = trained(truth, values, orders[:40])
    assert exact.noise_fraction < 0.01


def random_sequences(problem, count: int, seed: int) -> tuple[np.ndarray, list, list]:
    """Random valid sequences of ``problem`` as a cell logs them: each task's observed tool
    and setup codes, the actions and each step's clock difference."""
    env = AssemblySequenceEnv(problem)
    rng = np.random.default_rng(seed)
    n = problem.n_tasks
    values, sequences, step_times = None, [], []
    for episode in range(count):
        observation, info = env.reset(seed=seed + episode)
        clock, sequence, times = 0.0, [], []
        while True:
            action = int(rng.choice(np.flatnonzero(info["action_mask"])))
            observation, _, terminated, _, info = env.step(action)
            if values is None:
                values = np.zeros((n, len(observation) - n), dtype=np.int64)
            values[action] = observation[n:]
            sequence.append(action)
            times.append(info["assembly_time"] - clock)
            clock = info["assembly_time"]
            if terminated:
                break
        sequences.append(sequence)
        step_times.append(times)
    assert values is not None
    return values, sequences, step_times


@settings(max_examples=40, deadline=None)
@given(n=st.integers(3, 9), seed=st.integers(0, 10_000), episodes=st.integers(2, 6))
def test_after_a_few_deterministic_episodes_the_mean_predicts_every_seen_step(n, seed,
                                                                               episodes):
    problem = generate(n, seed)
    values, sequences, step_times = random_sequences(problem, episodes, seed)
    rng = np.random.default_rng(seed)
    belief = StepTimeBelief(values, step_times[0], **PRIORS)
    for sequence, times in zip(sequences, step_times, strict=True):
        belief.learn(sequence, times)
        draw = belief.sample(rng)
        assert draw.base.shape == (n,) and draw.corrections.shape == (n, n)
        assert draw.transition.shape == (n + 1, n)
        assert all(np.isfinite(a).all() for a in (draw.base, draw.corrections,
                                                  draw.transition))
    for _ in range(10):  # the chain settles on a small noise
        belief.sample(rng)
    mean = belief.mean()
    for sequence, times in zip(sequences, step_times, strict=True):
        assert mean.step_times(sequence) == pytest.approx(times, rel=2e-3)


def test_step_is_the_default_signal_and_both_signals_are_selectable():
    assert ModelBased.defaults["time_signal"] == "step"
    assert set(TIME_SIGNALS) == {"step", "episode"}
    for signal in TIME_SIGNALS:
        result = ModelBased("airplane", 0, time_signal=signal).learn(5)
        assert result.hyperparameters["time_signal"] == signal
    with pytest.raises(ConfigurationError, match="time_signal"):
        ModelBased("airplane", 0, time_signal="total").learn(1)


def test_the_step_signal_learns_a_24_task_problem_the_episode_signal_does_not():
    problem = generate(24, 3, n_preferences=0)
    best = solve(problem).best_wanted_time
    gaps = {}
    for signal in TIME_SIGNALS:
        result = ModelBased(problem, 0, time_signal=signal).learn(60)
        times = np.array([r.deterministic_time for r in result.records])
        gaps[signal] = times[50:].mean() / best - 1
    assert gaps["step"] <= 0.005
    assert gaps["episode"] > 0.02
