"""Budget curves: the gap and the cumulative unwanted after 50, 100, ... episodes."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from hrc_asp.cli import main
from hrc_asp.experiments.paper import read_trial
from hrc_asp.experiments.paper.metrics import (
    BUDGET_WINDOW,
    BUDGETS,
    TrialLog,
    budget_gap_curve,
    summarize_budgets,
    trial_budgets,
)
from hrc_asp.experiments.paper.report import budget_csv, budget_table


def make_log(times, unwanted=(), unfinished=(), algorithm="qlearning", seed=0,
             setting="deterministic") -> TrialLog:
    """A trial log from per-episode times; ``unwanted``/``unfinished``: 1-based episodes."""
    times = np.asarray(times, dtype=np.float64)
    flags = np.zeros(times.size, dtype=bool)
    flags[np.asarray(unwanted, dtype=int) - 1] = True
    finished = np.ones(times.size, dtype=bool)
    finished[np.asarray(unfinished, dtype=int) - 1] = False
    return TrialLog(algorithm, setting, seed, times + 0.25, times, flags, finished,
                    np.zeros(times.size, dtype=int))


def first_log() -> TrialLog:
    """120 episodes: 1-30 at 12, 31-50 at 11, 51-100 at 10.5, 101-120 at 10 (optimum 10).

    Unwanted: 45, 95, 96, and 50, which is also cut off (so it counts nowhere); 49 and 50
    cut off.
    """
    times = [12.0] * 30 + [11.0] * 20 + [10.5] * 50 + [10.0] * 20
    return make_log(times, unwanted=(45, 50, 95, 96), unfinished=(49, 50))


def second_log() -> TrialLog:
    """120 episodes at 11, the first five unwanted."""
    return make_log([11.0] * 120, unwanted=(1, 2, 3, 4, 5), seed=1)


# By hand, first log, budget 50: finished among episodes 1-50 are 1-48; the last 20 of them
# are 29-48 (29, 30 at 12; 31-48 at 11, of which 45 unwanted): wanted mean
# (2 * 12 + 17 * 11) / 19 = 211 / 19. Unwanted up to 50: episode 45 only (50 is cut off).
GAP_50 = 100 * (211 / 19 - 10) / 10
# Budget 100: episodes 81-100, all finished, at 10.5, 95 and 96 unwanted: gap 5 %; unwanted
# 45, 95, 96.
GAP_100 = 5.0


def test_gap_and_cumulative_unwanted_at_each_budget_by_hand():
    points = trial_budgets(first_log(), optimum=10.0)
    assert [p.budget for p in points] == [50, 100]  # 200 and beyond: past the 120 episodes
    assert points[0].gap_percent == pytest.approx(GAP_50)
    assert points[1].gap_percent == pytest.approx(GAP_100)
    assert [p.unwanted for p in points] == [1, 3]
    assert BUDGET_WINDOW == 20 and BUDGETS == (50, 100, 200, 500, 1000, 10_000)


def test_budgets_beyond_the_episodes_are_left_out_and_the_last_one_counts():
    assert [p.budget for p in trial_budgets(make_log([11.0] * 49), 10.0)] == []
    assert [p.budget for p in trial_budgets(make_log([11.0] * 100), 10.0)] == [50, 100]
    assert [p.budget for p in trial_budgets(make_log([11.0] * 1000), 10.0)] == \
        [50, 100, 200, 500, 1000]
    assert [p.budget for p in trial_budgets(make_log([11.0] * 300), 10.0,
                                            budgets=(10, 300, 301))] == [10, 300]


def test_unfinished_episodes_do_not_count_and_the_window_is_of_finished_ones():
    # 60 episodes: 1-40 at 12, 41-60 at 10; 41-55 cut off. The last 20 finished episodes up
    # to 50 are 21-40 (at 12): the cut-off ones are skipped, as in the final time.
    log = make_log([12.0] * 40 + [10.0] * 20, unwanted=(42, 43), unfinished=range(41, 56))
    (point,) = trial_budgets(log, optimum=10.0)
    assert point.gap_percent == pytest.approx(20.0)
    assert point.unwanted == 0  # 42 and 43 are cut off: not counted
    # Fewer than 20 finished before the budget: the mean of those there are.
    short = make_log([12.0] * 10 + [11.0] * 40, unfinished=range(11, 51))
    assert trial_budgets(short, 10.0)[0].gap_percent == pytest.approx(20.0)


def test_no_wanted_episode_in_the_window_gives_no_gap():
    log = make_log([11.0] * 50, unwanted=range(31, 51))
    (point,) = trial_budgets(log, optimum=10.0)
    assert math.isnan(point.gap_percent) and point.unwanted == 20


def test_the_curve_agrees_with_the_budget_points():
    for log in (first_log(), second_log()):
        curve = budget_gap_curve(log, optimum=10.0)
        assert curve.shape == (120,)
        for point in trial_budgets(log, 10.0):
            assert curve[point.budget - 1] == pytest.approx(point.gap_percent)
    # Episode 3 of the first log: the mean of episodes 1-3 (the window is shorter at first).
    assert budget_gap_curve(first_log(), 10.0)[2] == pytest.approx(20.0)
    rng = np.random.default_rng(5)
    times = rng.uniform(10, 14, 400)
    log = make_log(times, unwanted=np.flatnonzero(rng.random(400) < 0.4) + 1,
                   unfinished=np.flatnonzero(rng.random(400) < 0.2) + 1)
    curve = budget_gap_curve(log, 10.0)
    for budget in range(1, 401):
        point = trial_budgets(log, 10.0, budgets=(budget,))[0]
        if math.isnan(point.gap_percent):
            assert math.isnan(curve[budget - 1])
        else:
            assert curve[budget - 1] == pytest.approx(point.gap_percent, abs=1e-9)


def test_summary_over_seeds_by_hand():
    (summary_50, summary_100) = summarize_budgets([first_log(), second_log()], 10.0)
    assert (summary_50.algorithm, summary_50.setting, summary_50.seeds) == \
        ("qlearning", "deterministic", 2)
    assert summary_50.budget == 50 and summary_100.budget == 100
    # Seed 1: 10 % at both budgets, 5 unwanted at both. Standard deviation with ddof 0.
    assert summary_50.gap_percent == (pytest.approx((GAP_50 + 10) / 2),
                                      pytest.approx(abs(GAP_50 - 10) / 2))
    assert summary_50.unwanted == (pytest.approx(3.0), pytest.approx(2.0))
    assert summary_100.gap_percent == (pytest.approx(7.5), pytest.approx(2.5))
    assert summary_100.unwanted == (pytest.approx(4.0), pytest.approx(1.0))


def test_a_budget_is_summarized_only_where_every_seed_reached_it():
    shorter = make_log([11.0] * 60, seed=2)
    summaries = summarize_budgets([first_log(), shorter], 10.0)
    assert [(s.budget, s.seeds) for s in summaries] == [(50, 2)]


def test_summaries_follow_the_report_order():
    logs = [make_log([11.0] * 60, algorithm=a, setting=s)
            for a in ("greedy", "a2c", "qlearning") for s in ("stochastic", "deterministic")]
    order = [(s.algorithm, s.setting) for s in summarize_budgets(logs, 10.0)]
    assert order == [("qlearning", "deterministic"), ("qlearning", "stochastic"),
                     ("a2c", "deterministic"), ("a2c", "stochastic"),
                     ("greedy", "deterministic"), ("greedy", "stochastic")]


def test_budget_table_and_csv():
    logs = [first_log(), second_log(), make_log([10.0] * 60, algorithm="greedy")]
    summaries = summarize_budgets(logs, 10.0)
    table = budget_table(summaries)
    lines = table.splitlines()
    assert lines[0] == ("| algorithm | setting | seeds | 50 episodes | 100 episodes "
                        "| paper, 10 000 episodes |")
    assert lines[2] == (f"| qlearning | deterministic | 2 | {(GAP_50 + 10) / 2:.2f} ± "
                        f"{abs(GAP_50 - 10) / 2:.2f} / 3.0 ± 2.0 | 7.50 ± 2.50 / 4.0 ± 1.0 "
                        "| 0.47 / 56 ± 17 |")
    assert lines[3] == "| greedy | deterministic | 1 | 0.00 ± 0.00 / 0.0 ± 0.0 | - | - |"
    assert len(lines) == 4
    rows = list(csv.reader(budget_csv(summaries).splitlines()))
    assert rows[0] == ["algorithm", "setting", "budget", "seeds", "gap_percent_mean",
                       "gap_percent_std", "unwanted_mean", "unwanted_std"]
    assert rows[1][:4] == ["qlearning", "deterministic", "50", "2"]
    assert float(rows[2][4]) == pytest.approx(7.5) and float(rows[2][7]) == pytest.approx(1.0)
    assert rows[3][:4] == ["greedy", "deterministic", "50", "1"] and len(rows) == 4


def test_no_wanted_window_shows_as_a_dash():
    log = make_log([11.0] * 50, unwanted=range(31, 51))
    assert "| - / 20.0 ± 0.0 |" in budget_table(summarize_budgets([log], 10.0))


def test_plot_writes_the_budget_table_and_figure(tmp_path):
    out = tmp_path / "run"
    assert main(["reproduce", "--algorithms", "random,greedy", "--seeds", "0-1",
                 "--episodes", "120", "--out", str(out), "--jobs", "1"]) == 0
    before = {name: (out / name).read_bytes() for name in ("summary.csv",)}
    for name in ("report.md", "budget.csv", "figures/budget.png"):
        (out / name).unlink()
    assert main(["plot", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "| algorithm | setting | seeds | 50 episodes | 100 episodes |" in text
    assert "200 episodes" not in text
    assert "![budget curves](figures/budget.png)" in text
    assert (out / "figures" / "budget.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "summary.csv").read_bytes() == before["summary.csv"]
    # The numbers, from the trial logs themselves: greedy always takes 71.5 t.u., wanted.
    assert "| greedy | deterministic | 2 | 6.72 ± 0.00 / 0.0 ± 0.0 | 6.72 ± 0.00 / 0.0 ± 0.0 |" \
        in text
    rows = list(csv.DictReader((out / "budget.csv").read_text().splitlines()))
    assert len(rows) == 2 * 2 * 2  # 2 algorithms x 2 settings x budgets 50 and 100
    row = next(r for r in rows if (r["algorithm"], r["setting"], r["budget"]) ==
               ("random", "deterministic", "100"))
    logs = [read_trial(out / "trials" / f"random-deterministic-seed0{seed}.csv")
            for seed in (0, 1)]
    unwanted = [int((log.unwanted & log.finished)[:100].sum()) for log in logs]
    assert float(row["unwanted_mean"]) == pytest.approx(np.mean(unwanted))
    gaps = []
    for log in logs:
        window = log.deterministic_time[:100][log.finished[:100]][-20:]
        wanted = window[~log.unwanted[:100][log.finished[:100]][-20:]]
        gaps.append(100 * (wanted.mean() - 67.0) / 67.0)
    assert float(row["gap_percent_mean"]) == pytest.approx(np.mean(gaps))
    assert float(row["gap_percent_std"]) == pytest.approx(np.std(gaps))


def test_a_budget_below_one_episode_is_refused():
    from hrc_asp.errors import ConfigurationError

    with pytest.raises(ConfigurationError, match="at least 1 episode"):
        trial_budgets(first_log(), 10.0, budgets=(0, 50))


def test_budget_figure_of_uneven_synthetic_logs(tmp_path):
    from hrc_asp.experiments.paper.figures import budget_figure

    logs = [first_log(), make_log([11.0] * 10, algorithm="greedy", setting="stochastic"),
            make_log([11.0] * 50, unwanted=range(1, 51), algorithm="random")]
    path = budget_figure(tmp_path / "budget.png", logs, 10.0)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_papers_numbers_stand_only_beside_the_airplane(tmp_path):
    """The paper's columns are of its airplane; beside a generated problem they would mislead."""
    problem = tmp_path / "gen.toml"
    assert main(["generate", "--tasks", "6", "--seed", "1", "--out", str(problem)]) == 0
    out = tmp_path / "gen"
    assert main(["reproduce", "--algorithms", "random,greedy", "--seeds", "0-1",
                 "--settings", "deterministic", "--episodes", "100", "--problem", str(problem),
                 "--out", str(out), "--jobs", "1"]) == 0
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "## Budget curves" in report and "| greedy | deterministic | 2 |" in report
    assert "paper:" not in report and "paper," not in report and "64 t.u." not in report
