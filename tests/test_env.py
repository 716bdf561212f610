"""The Gymnasium environment: observations, masks, invalid-action modes, info, rendering.
(The API checkers and the seeding contract are ``test_env_checkers.py``'s.)"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from problems import AIRPLANE

import hrc_asp
from hrc_asp.envs import ASSEMBLY_SEQUENCE_ID, AssemblySequenceEnv, make_assembly_sequence
from hrc_asp.errors import InvalidActionError


def play(env: gym.Env, ids: list[int], seed: int | None = None):
    """Step through a sequence of task ids; return the last step's result."""
    env.reset(seed=seed)
    result = None
    for tid in ids:
        result = env.step(AIRPLANE.index_of[tid])
    return result


def test_make_with_problem_name_path_or_object(tmp_path, tiny_problem):
    path = tmp_path / "p.toml"
    path.write_text(hrc_asp.problem_to_toml(hrc_asp.generate(5, seed=2)))
    for problem in ("airplane", str(path), tiny_problem):
        env = gym.make(ASSEMBLY_SEQUENCE_ID, problem=problem)
        n = env.unwrapped.problem.n_tasks
        assert env.action_space == gym.spaces.Discrete(n)
        assert env.observation_space == gym.spaces.MultiDiscrete(
            [2] * n + [env.unwrapped.problem.n_tools + 1])


def test_observation_encodes_done_tasks_and_tool():
    env = AssemblySequenceEnv()
    obs, info = env.reset(seed=0)
    assert obs.tolist() == [0] * 8 + [0]
    assert info["action_mask"].tolist() == [True, False, False, False, False, False, True, True]
    obs, *_ = env.step(AIRPLANE.index_of[7])
    assert obs.tolist() == [0, 0, 0, 0, 0, 0, 1, 0, 2]
    obs, *_, info = env.step(AIRPLANE.index_of[1])
    assert obs.tolist() == [1, 0, 0, 0, 0, 0, 1, 0, 1]
    # After 1: tasks 2, 3, 4, 6 and 8 open; 5 still waits for 4.
    assert info["action_mask"].tolist() == [False, True, True, True, False, True, False, True]
    assert np.array_equal(env.action_masks(), info["action_mask"])
    obs[0] = 7  # observations are the caller's to keep or change
    assert env.step(AIRPLANE.index_of[4])[0][0] == 1


def test_history_digits_show_the_last_task_and_a_broken_rule():
    env = AssemblySequenceEnv(observe_history=True)
    assert env.observation_space == gym.spaces.MultiDiscrete([2] * 8 + [3, 9, 2])
    obs, _ = env.reset(seed=0)
    assert obs.tolist()[-3:] == [0, 0, 0]  # no tool, no last task, nothing broken
    obs, *_ = env.step(AIRPLANE.index_of[7])
    assert obs.tolist()[-3:] == [2, AIRPLANE.index_of[7] + 1, 0]
    obs, *_ = env.step(AIRPLANE.index_of[8])  # 8 directly after 7 breaks a default rule
    assert obs.tolist()[-3:] == [1, AIRPLANE.index_of[8] + 1, 1]
    obs, *_ = env.step(AIRPLANE.index_of[1])  # the rule stays broken
    assert obs.tolist()[-3:] == [1, AIRPLANE.index_of[1] + 1, 1]
    # The paper's observation cannot tell this state from the same tasks done as 8, 7, 1.
    paper = AssemblySequenceEnv()
    assert play(paper, [7, 8, 1])[0].tolist() == play(paper, [8, 7, 1])[0].tolist()
    assert play(env, [7, 8, 1])[0].tolist() != play(env, [8, 7, 1])[0].tolist()


def test_dict_observation_carries_the_mask():
    env = make_assembly_sequence(observation_format="dict")
    obs, info = env.reset(seed=0)
    assert set(obs) == {"observation", "action_mask"}
    assert obs["action_mask"].dtype == np.int8
    assert obs["action_mask"].astype(bool).tolist() == info["action_mask"].tolist()
    assert env.observation_space.contains(obs)


def test_final_info_of_a_finished_episode():
    env = AssemblySequenceEnv()
    _, reward, terminated, truncated, info = play(env, [7, 1, 8, 4, 5, 2, 6, 3], seed=0)
    assert terminated and not truncated
    assert info["finished"] is True
    assert env.sequence() == [7, 1, 8, 4, 5, 2, 6, 3]
    assert info["assembly_time"] == pytest.approx(67.0)
    assert info["deterministic_time"] == pytest.approx(67.0)
    assert info["unwanted"] is False
    assert reward == 0.0  # the very first finished assembly
    *_, info = play(env, [1, 2, 3, 4, 5, 6, 7, 8])
    assert info["unwanted"] is True and info["assembly_time"] == pytest.approx(71.5)


def test_stochastic_info_separates_experienced_and_deterministic_time():
    env = AssemblySequenceEnv(stochastic=True)
    *_, info = play(env, [7, 1, 8, 4, 5, 2, 6, 3], seed=3)
    assert info["deterministic_time"] == pytest.approx(67.0)
    assert info["assembly_time"] != pytest.approx(67.0)
    assert abs(info["assembly_time"] - 67.0) < 15


def test_penalize_mode_keeps_the_state_and_truncates():
    env = AssemblySequenceEnv(invalid_action="penalize", max_steps=10)
    obs, _ = env.reset(seed=0)
    blocked = AIRPLANE.index_of[5]  # waits for 1 and 4
    for step in range(1, 11):
        new_obs, reward, terminated, truncated, info = env.step(blocked)
        assert reward == -1.0 and not terminated
        assert np.array_equal(new_obs, obs)
        assert truncated == (step == 10)
    assert info["finished"] is False and env.sequence() == []
    with pytest.raises(InvalidActionError, match="reset"):
        env.step(0)


def test_terminate_mode_ends_the_episode():
    env = AssemblySequenceEnv(invalid_action="terminate")
    env.reset(seed=0)
    env.step(AIRPLANE.index_of[1])
    _, reward, terminated, truncated, info = env.step(AIRPLANE.index_of[1])  # done already
    assert (reward, terminated, truncated) == (-1.0, True, False)
    assert info["finished"] is False and env.sequence() == [1]


def test_raise_mode_names_the_action_and_the_reason():
    env = AssemblySequenceEnv(invalid_action="raise")
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match=r"action 4 \(task 5\) waits for tasks \[1, 4\]"):
        env.step(AIRPLANE.index_of[5])
    env.step(AIRPLANE.index_of[1])
    with pytest.raises(InvalidActionError, match="already done"):
        env.step(AIRPLANE.index_of[1])


@pytest.mark.parametrize("bad", [8, -1, 1.5, "2", None])
def test_actions_outside_the_space_always_raise(bad):
    env = AssemblySequenceEnv(invalid_action="penalize")
    env.reset(seed=0)
    with pytest.raises(InvalidActionError):
        env.step(bad)


@pytest.mark.parametrize("kwargs", [{"invalid_action": "ignore"}, {"max_steps": 3},
                                    {"render_mode": "rgb"}, {"problem": "no-such"}])
def test_bad_constructor_arguments(kwargs):
    with pytest.raises(ValueError):
        AssemblySequenceEnv(**kwargs)


def test_ansi_render_shows_sequence_tool_and_clock():
    env = gym.make(ASSEMBLY_SEQUENCE_ID, render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    assert "0/8 tasks done" in text and "next possible tasks: 1 7 8" in text
    for tid in (7, 1, 8):
        env.step(AIRPLANE.index_of[tid])
    text = env.render()
    assert "sequence: 7 -> 1 -> 8" in text
    assert "tool 1" in text and "clock 32.00 t.u." in text  # 11 + 12 + 9


def test_normalizer_persists_across_resets_and_can_be_shared():
    shared = hrc_asp.RewardNormalizer()
    envs = [AssemblySequenceEnv(normalizer=shared) for _ in range(2)]
    for env in envs:
        play(env, [7, 1, 8, 4, 5, 2, 6, 3], seed=0)
    assert shared.episodes == 2 and envs[0].normalizer is shared


def test_state_caches_stay_within_their_bound(monkeypatch):
    problem = hrc_asp.generate(40, seed=3)

    def run(env, record=None):
        """20 random masked episodes (or those of ``record``): observations, rewards, actions."""
        rng = np.random.default_rng(0)
        out, sizes = [], []
        for episode in range(20):
            obs, info = env.reset(seed=episode)
            done = False
            while not done:
                action = int(rng.choice(np.flatnonzero(info["action_mask"])))
                env.mdp.valid_actions()
                obs, reward, terminated, truncated, info = env.step(action)
                out.append((obs.tolist(), reward, action))
                done = terminated or truncated
            sizes.append((len(env.mdp._valid_cache), len(env.mdp._actions_cache),
                          len(env._arrays)))
        return out, sizes

    unbounded, unbounded_sizes = run(AssemblySequenceEnv(problem, observe_history=True))
    assert min(unbounded_sizes[-1]) > 250  # many more states than the bound below
    monkeypatch.setattr(hrc_asp.mdp.cache, "STATE_CACHE_SIZE", 50)
    bounded, sizes = run(AssemblySequenceEnv(problem, observe_history=True))
    assert bounded == unbounded, "the bound changes nothing but memory"
    assert all(0 < size <= 50 for episode in sizes for size in episode), sizes


def test_a_refused_action_is_not_a_step():
    env = AssemblySequenceEnv(invalid_action="raise", max_steps=AIRPLANE.n_tasks)
    env.reset(seed=0)
    for _ in range(3):
        with pytest.raises(InvalidActionError, match="waits for"):
            env.step(AIRPLANE.index_of[5])
    results = [env.step(AIRPLANE.index_of[tid]) for tid in [7, 1, 8, 4, 5, 2, 6, 3]]
    assert [r[2] for r in results] == [False] * 7 + [True]  # terminated at the end
    assert not any(r[3] for r in results), "the refused actions did not count towards max_steps"
