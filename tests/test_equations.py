"""Eq. 16-18 against values computed by hand on the paper's airplane."""

from __future__ import annotations

import numpy as np
import pytest
from problems import AIRPLANE

from hrc_asp import AssemblyMDP, RewardNormalizer
from hrc_asp.envs.gantt import sequence_schedule
from hrc_asp.mdp.times import MIN_TIME_FRACTION


def actions(ids: list[int]) -> list[int]:
    return [AIRPLANE.index_of[i] for i in ids]


def run(mdp: AssemblyMDP, ids: list[int]) -> list[float]:
    """Play a sequence of task ids; return each task's deterministic time (eq. 18)."""
    mdp.reset()
    times = []
    for a in actions(ids):
        times.append(mdp.task_time(a))
        mdp.step(a)
    return times


# Eq. 18, t_i = t_b[i] + sum_k y_k t_c[k][i] + x_i t_t, task by task (tables 3 and 4, t_t = 2):
#   7: 11 (first tool, tool 2, is picked up: no change)                 = 11
#   1: 10 + t_c[7][1] = 0, change 2 -> 1: + 2                           = 12
#   8: 9 (t_c[2][8] = +1 does not apply: 2 not done)                     = 9
#   4: 6 (no correction from 7, 1 or 8)                                  = 6
#   5: 12 (t_c[4][5] is blank)                                           = 12
#   2: 7 + t_c[4][2] (-0.5) + t_c[5][2] (-1)                             = 5.5
#   6: 8 + t_c[2][6] (-1) + t_c[5][6] (-2)                               = 5
#   3: 8 + t_c[2][3] (-1) + t_c[5][3] (-0.5)                             = 6.5
#   total 67.0, the optimum; wanted (no 8 right after 7, no 2 right after 8).
OPTIMAL = [7, 1, 8, 4, 5, 2, 6, 3]
OPTIMAL_TIMES = [11, 12, 9, 6, 12, 5.5, 5, 6.5]

# In file order, with two tool changes around task 7:
#   1: 10 | 2: 7 | 3: 8 - 1 = 7 | 4: 6 - 1.5 = 4.5 | 5: 12 | 6: 8 - 1 - 2 = 5
#   7: 11 + t_c[5][7] (+1) + change 1 -> 2 (+2) = 14 | 8: 9 + t_c[2][8] (+1) + change (+2) = 12
#   total 71.5; unwanted: 8 directly follows 7.
IN_ORDER = [1, 2, 3, 4, 5, 6, 7, 8]
IN_ORDER_TIMES = [10, 7, 7, 4.5, 12, 5, 14, 12]

# 1: 10 | 8: 9 | 2: 7 | 3: 7 | 4: 4.5 | 5: 12 | 6: 5 | 7: 11 + 1 + 2 = 14; total 68.5;
# unwanted: 2 directly follows 8.
EIGHT_THEN_TWO = [1, 8, 2, 3, 4, 5, 6, 7]
EIGHT_THEN_TWO_TIMES = [10, 9, 7, 7, 4.5, 12, 5, 14]


@pytest.mark.parametrize(
    ("ids", "expected", "unwanted"),
    [(OPTIMAL, OPTIMAL_TIMES, False), (IN_ORDER, IN_ORDER_TIMES, True),
     (EIGHT_THEN_TWO, EIGHT_THEN_TWO_TIMES, True)],
)
def test_task_times_and_assembly_time_by_hand(ids, expected, unwanted):
    mdp = AssemblyMDP(AIRPLANE)
    assert run(mdp, ids) == pytest.approx(expected)
    assert mdp.finished
    assert mdp.deterministic_time == pytest.approx(sum(expected))
    assert mdp.assembly_time == pytest.approx(sum(expected))
    assert mdp.unwanted is unwanted
    assert AIRPLANE.sequence_time(actions(ids)) == pytest.approx(sum(expected))
    assert AIRPLANE.sequence_task_times(actions(ids)) == pytest.approx(expected)
    # The single-agent env's picture draws the same times, end to end.
    (rows,) = sequence_schedule(AIRPLANE, actions(ids)).values()
    assert [tid for tid, _, _ in rows] == ids
    assert [end - start for _, start, end in rows] == pytest.approx(expected)
    assert all(rows[k][2] == rows[k + 1][1] for k in range(len(rows) - 1))


def test_first_pickup_as_tool_change_adds_tool_change_time_once():
    # The same optimal sequence, now paying t_t = 2 for picking up tool 2 first: 67 + 2.
    problem = AIRPLANE.replace(first_pickup_is_change=True)
    mdp = AssemblyMDP(problem)
    times = run(mdp, OPTIMAL)
    assert times[0] == 13.0
    assert mdp.deterministic_time == pytest.approx(69.0)


class FixedNormal:
    """A stand-in generator: normal(mean, sd) returns mean + z * sd for a fixed z."""

    def __init__(self, z: float) -> None:
        self.z = z
        self.calls: list[tuple[float, float]] = []

    def normal(self, mean: float, sd: float) -> float:
        self.calls.append((mean, sd))
        return mean + self.z * sd


def test_stochastic_time_draws_from_normal_with_ten_percent_sd():
    # Eq. 17, stochastic: each task's time ~ N(t_i, (0.1 t_i)^2). With z = +1 every draw is
    # 1.1 t_i, so the total is 1.1 * 67 = 73.7 while the deterministic time stays 67.
    mdp = AssemblyMDP(AIRPLANE, stochastic=True)
    rng = FixedNormal(1.0)
    mdp.reset(rng=rng)  # type: ignore[arg-type]
    for a in actions(OPTIMAL):
        mdp.step(a)
    assert rng.calls == [pytest.approx((t, 0.1 * t)) for t in OPTIMAL_TIMES]
    assert mdp.assembly_time == pytest.approx(73.7)
    assert mdp.deterministic_time == pytest.approx(67.0)


def test_stochastic_time_is_clipped_at_a_small_positive_fraction():
    mdp = AssemblyMDP(AIRPLANE, stochastic=True)
    mdp.reset(rng=FixedNormal(-50.0))  # type: ignore[arg-type]
    for a in actions(OPTIMAL):
        mdp.step(a)
    assert mdp.assembly_time == pytest.approx(MIN_TIME_FRACTION * 67.0)


def test_stochastic_times_have_the_documented_spread():
    mdp = AssemblyMDP(AIRPLANE, stochastic=True)
    mdp.reset(rng=np.random.default_rng(0))
    first = actions([7])[0]
    draws = []
    for _ in range(4000):
        mdp.reset()
        mdp.step(first)
        draws.append(mdp.assembly_time)
    assert np.mean(draws) == pytest.approx(11.0, abs=0.06)
    assert np.std(draws) == pytest.approx(1.1, rel=0.05)


def test_reward_normalizer_by_hand():
    norm = RewardNormalizer()
    # 1st finished, wanted: nothing to compare with -> 0. History [70], min = max = 70.
    assert norm(70.0, unwanted=False) == 0.0
    # min = max = 70: degenerate range -> 0 (not NaN). min becomes 68.
    assert norm(68.0, unwanted=False) == 0.0
    assert (norm.min_time, norm.max_time) == (68.0, 70.0)
    # (70 - 75) / (70 - 68) = -2.5. Filter: previous [70, 68] -> mean 69, std 1, and
    # |75 - 69| = 6 > 2 * 1, so 75 is an outlier and max stays 70.
    assert norm(75.0, unwanted=False) == pytest.approx(-2.5)
    assert norm.max_time == 70.0
    # (70 - 69) / 2 = 0.5
    assert norm(69.0, unwanted=False) == pytest.approx(0.5)
    # (70 - 72) / 2 = -1. Filter: previous [70, 68, 75, 69] -> mean 70.5,
    # variance (0.25 + 6.25 + 20.25 + 2.25) / 4 = 7.25, 2 std = 5.39 >= |72 - 70.5| -> max = 72.
    assert norm(72.0, unwanted=False) == pytest.approx(-1.0)
    assert norm.max_time == 72.0
    # Unwanted -> -1, whatever the time; the time still enters the history (min = 60).
    assert norm(60.0, unwanted=True) == -1.0
    assert norm.min_time == 60.0
    # (72 - 66) / (72 - 60) = 0.5
    assert norm(66.0, unwanted=False) == pytest.approx(0.5)
    assert norm.episodes == 7
    assert norm.recent_times == [70.0, 68.0, 75.0, 69.0, 72.0, 60.0, 66.0]


def test_reward_normalizer_filter_uses_only_the_window():
    norm = RewardNormalizer(window=2)
    for t in (50.0, 90.0, 60.0, 60.0):
        norm(t, unwanted=False)
    # max went 50 -> 90? previous [50] (one time: no spread, accepted) -> 90. Then window is
    # [60, 60] (std 0), so 61 is rejected as max although the whole history's spread is wide.
    assert norm.max_time == 90.0
    norm.max_time = 60.0  # pretend, to isolate the filter decision
    assert not norm.accepts_as_max(61.0)
    assert norm.accepts_as_max(60.0)


def test_reward_normalizer_state_round_trip_and_reset():
    norm = RewardNormalizer()
    for t in (70.0, 65.0, 72.0, 68.0):
        norm(t, unwanted=False)
    copy = RewardNormalizer.from_state(norm.state_dict())
    assert copy.state_dict() == norm.state_dict()
    assert copy.score(66.0, False) == norm.score(66.0, False)
    norm.reset()
    assert norm.episodes == 0 and norm.min_time is None and norm.score(66.0, False) == 0.0


def test_mdp_reward_comes_only_at_the_end_and_uses_the_normalizer():
    norm = RewardNormalizer()
    mdp = AssemblyMDP(AIRPLANE, normalizer=norm)
    rewards = []
    for ids in (IN_ORDER, OPTIMAL, EIGHT_THEN_TWO, OPTIMAL):
        mdp.reset()
        for a in actions(ids):
            rewards.append(mdp.step(a))
    finals = [r for r, finished in rewards if finished]
    assert all(r == 0.0 for r, finished in rewards if not finished)
    # 71.5 unwanted -> -1 (history [71.5]); 67 -> min = max = 71.5 degenerate -> 0;
    # 68.5 unwanted -> -1; 67 -> (71.5 - 67) / (71.5 - 67) = 1.
    assert finals == [-1.0, 0.0, -1.0, pytest.approx(1.0)]
