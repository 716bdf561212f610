"""MDP invariants on random problems (hypothesis)."""

from __future__ import annotations

import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import respects_precedence, task_time

import hrc_asp
from hrc_asp import AssemblyMDP
from hrc_asp.errors import InvalidActionError

problems = st.builds(
    lambda n, seed, p, d, k: hrc_asp.generate(n, seed, edge_probability=p, correction_density=d,
                                              n_preferences=k),
    st.integers(1, 14), st.integers(0, 100_000), st.floats(0.0, 0.7), st.floats(0.0, 0.6),
    st.integers(0, 4),
)


@settings(max_examples=80, deadline=None)
@given(problems, st.integers(0, 2**32 - 1), st.booleans())
def test_masked_episode_ends_in_n_steps_with_a_feasible_sequence(problem, seed, stochastic):
    mdp = AssemblyMDP(problem, stochastic=stochastic)
    mdp.reset(rng=np.random.default_rng(seed))
    rng = random.Random(seed)
    done_ids: set[int] = set()
    tool = 0
    expected_total = 0.0
    for step in range(problem.n_tasks):
        assert not mdp.finished
        mask = mdp.action_mask()
        # The mask is exactly "not done and every prerequisite done".
        expected = [t.id not in done_ids and set(t.after) <= done_ids for t in problem.tasks]
        assert mask.tolist() == expected
        assert mask.any(), "a precedence DAG always leaves some task to do"
        action = rng.choice(mdp.valid_actions())
        task = problem.tasks[action]
        # Eq. 18 from the reference, term by term, before the step.
        expected_total += task_time(problem, task.id, done_ids, tool)
        assert mdp.task_time(action) == pytest.approx(task_time(problem, task.id, done_ids, tool))
        reward, finished = mdp.step(action)
        done_ids.add(task.id)
        tool = task.tool
        assert finished == (step == problem.n_tasks - 1)
        if not finished:
            assert reward == 0.0
    assert mdp.finished and len(mdp.sequence) == problem.n_tasks
    ids = tuple(mdp.sequence_ids)
    assert sorted(ids) == sorted(problem.task_ids)
    assert respects_precedence(problem, ids)
    assert mdp.deterministic_time == pytest.approx(expected_total)
    assert mdp.unwanted == problem.is_unwanted(ids)
    if not stochastic:
        assert mdp.assembly_time == pytest.approx(expected_total)
    else:
        assert mdp.assembly_time > 0
    with pytest.raises(InvalidActionError):
        mdp.step(0)


@settings(max_examples=40, deadline=None)
@given(problems, st.integers(0, 2**32 - 1))
def test_invalid_actions_raise_and_leave_the_state_unchanged(problem, seed):
    mdp = AssemblyMDP(problem)
    rng = random.Random(seed)
    while not mdp.finished:
        invalid = [a for a in range(problem.n_tasks) if not mdp.is_valid(a)]
        before = (mdp.done_mask, mdp.tool, list(mdp.sequence), mdp.assembly_time)
        for a in [*invalid, -1, problem.n_tasks]:
            with pytest.raises(InvalidActionError) as err:
                mdp.step(a)
            assert str(a) in str(err.value)
            assert (mdp.done_mask, mdp.tool, list(mdp.sequence), mdp.assembly_time) == before
        mdp.step(rng.choice(mdp.valid_actions()))


@settings(max_examples=30, deadline=None)
@given(problems, st.integers(0, 2**32 - 1))
def test_reward_is_minus_one_exactly_for_unwanted_and_finite_otherwise(problem, seed):
    mdp = AssemblyMDP(problem, stochastic=True)
    mdp.reset(rng=np.random.default_rng(seed))
    rng = random.Random(seed)
    for _ in range(20):
        mdp.reset()
        reward, finished = 0.0, False
        while not finished:
            reward, finished = mdp.step(rng.choice(mdp.valid_actions()))
        assert np.isfinite(reward)
        if mdp.unwanted:
            assert reward == -1.0
    assert mdp.normalizer.episodes == 20


def test_normalizer_is_shared_between_mdps():
    shared = hrc_asp.RewardNormalizer()
    a = AssemblyMDP("airplane", normalizer=shared)
    b = AssemblyMDP("airplane", normalizer=shared)
    for mdp in (a, b):
        while not mdp.finished:
            mdp.step(mdp.valid_actions()[0])
    assert shared.episodes == 2


def test_action_of_wrong_type_is_rejected():
    mdp = AssemblyMDP("airplane")
    with pytest.raises(InvalidActionError, match="integer"):
        mdp.step(1.5)  # type: ignore[arg-type]
    mdp.step(np.int64(0))  # NumPy integers are fine
    assert isinstance(mdp.done_mask, int)
