"""Tabular Q-Learning does what eq. 5 says: a replay of its episodes by hand gives its table.

The table, the masked max, the terminal target, the first-index tie rule of the greedy choice
and the epsilon schedule (linear over ``epsilon_decay_fraction`` of the budget, then
``epsilon_end``) are each checked against an independent computation from the episode log.
"""

from __future__ import annotations

import numpy as np
import pytest

import hrc_asp
from hrc_asp.envs import AssemblySequenceEnv
from hrc_asp.policies.baselines import state_key
from hrc_asp.policies.qlearning import QLearning
from hrc_asp.seeding import trial_seeds

SEED = 3


def train(problem: hrc_asp.AssemblyProblem, episodes: int, **given: float):
    """Q-Learning on ``problem`` (deterministic, masked) with ``given`` over the defaults."""
    result = QLearning(problem, SEED, **given).learn(episodes)
    return result, result.hyperparameters


def replay(problem: hrc_asp.AssemblyProblem, result, hp, greedy_from: int | None = None,
           seed: int | None = None):
    """The Q-table eq. 5 gives for the logged episodes, computed step by step by hand.

    A fresh environment (its rewards unused) gives each step's state and mask; the reward is
    the logged one, paid at the last step. From episode ``greedy_from`` on, each logged action
    must be the first valid action of highest value in the table built so far. With ``seed``
    (the trial's), each logged action must be the one epsilon-greedy draws from the learner's
    stream with epsilon decaying linearly from ``epsilon_start`` at episode 0 to
    ``epsilon_end`` at episode round(fraction x budget), constant after.
    """
    n = problem.n_tasks
    index = {task.id: k for k, task in enumerate(problem.tasks)}
    alpha, gamma, q0 = hp["learning_rate"], hp["gamma"], hp["initial_q"]
    table: dict[tuple[int, ...], np.ndarray] = {}

    def row(state: tuple[int, ...]) -> np.ndarray:
        return table.setdefault(state, np.full(n, q0))

    env = AssemblySequenceEnv(problem, invalid_action="raise")
    rng = None if seed is None else np.random.default_rng(trial_seeds(seed).learner)
    decay_end = round(hp["epsilon_decay_fraction"] * len(result.records))
    for record in result.records:
        observation, info = env.reset()
        actions = [index[i] for i in record.sequence]
        share = max(0.0, (decay_end - record.episode) / decay_end)
        epsilon = hp["epsilon_end"] + share * (hp["epsilon_start"] - hp["epsilon_end"])
        for t, action in enumerate(actions):
            state, mask = state_key(observation, n), info["action_mask"]
            if rng is not None:
                valid = np.flatnonzero(mask)
                values = row(state)
                drawn = valid[rng.integers(valid.size)] if rng.random() < epsilon else \
                    valid[np.argmax(values[valid])]
                assert action == drawn, (record.episode, t)
            if greedy_from is not None and record.episode >= greedy_from:
                values = row(state)
                valid = np.flatnonzero(mask)
                assert action == valid[np.argmax(values[valid])], (record.episode, t)
            observation, _, terminated, _, info = env.step(action)
            if t == len(actions) - 1:
                assert terminated
                target = record.reward
            else:
                next_row, next_mask = row(state_key(observation, n)), info["action_mask"]
                target = gamma * max(next_row[a] for a in range(n) if next_mask[a])
            q = row(state)
            q[action] = (1 - alpha) * q[action] + alpha * target
    return table


@pytest.mark.parametrize("given", [
    {"learning_rate": 0.3, "epsilon_start": 1.0, "epsilon_end": 1.0},
    {"learning_rate": 0.7, "gamma": 0.9, "initial_q": 0.5, "epsilon_decay_fraction": 0.5},
])
def test_table_is_eq5_replayed_by_hand(given, airplane):
    problem = airplane
    result, hp = train(problem, 60, **given)
    expected = replay(problem, result, hp)
    table = result.policy.table
    assert set(table) == set(expected)
    for state, values in expected.items():
        np.testing.assert_allclose(table[state], values, rtol=0, atol=1e-12)


def test_greedy_after_the_decay_and_first_index_ties(airplane):
    """epsilon_end 0: every episode after the decay (half of 40) is greedy on the table."""
    problem = airplane.replace(preferences=())
    result, hp = train(problem, 40, epsilon_start=1.0, epsilon_end=0.0,
                       epsilon_decay_fraction=0.5)
    replay(problem, result, hp, greedy_from=20)
    # Before the decay ends exploration happens: episodes are not all the greedy sequence.
    with pytest.raises(AssertionError):
        replay(problem, result, hp, greedy_from=0)


@pytest.mark.parametrize(("episodes", "fraction"), [(40, 0.5), (37, 0.3), (25, 1.0)])
def test_behaviour_is_the_documented_epsilon_schedule(episodes, fraction, airplane):
    """Each logged action is the one epsilon-greedy with the docstring's schedule draws."""
    problem = airplane
    result, hp = train(problem, episodes, epsilon_start=0.9, epsilon_end=0.05,
                       epsilon_decay_fraction=fraction)
    replay(problem, result, hp, seed=SEED)
    # The check sees the schedule: a schedule two episodes late draws other actions.
    late = {**hp, "epsilon_decay_fraction": fraction + 2 / episodes}
    with pytest.raises(AssertionError):
        replay(problem, result, late, seed=SEED)
