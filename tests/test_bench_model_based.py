"""The model-based budget table's numbers: recomputed from logged sequences, windows, seeds."""

from __future__ import annotations

import importlib.util
import itertools
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from hrc_asp.problem.io import load_problem

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "benchmarks" / "bench_model_based.py"


def _load():
    spec = importlib.util.spec_from_file_location("bench_model_based", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


bench = _load()
#: The airplane's best wanted sequence (action indices) and its time.
BEST = [6, 0, 7, 3, 4, 1, 5, 2]


def _row(problem, sequence, finished=True, logged_time="1.0"):
    """A log row of a sequence of action indices (the log holds task ids)."""
    return {"sequence": " ".join(map(str, problem.ids_of(sequence))), "finished": str(finished),
            "deterministic_time": logged_time, "unwanted": "False"}


def _unwanted_sequence(problem):
    """The first feasible unwanted sequence of action indices (rules name task ids)."""
    return next(list(s) for s in itertools.permutations(range(problem.n_tasks))
                if problem.is_feasible(s) and problem.is_unwanted(problem.ids_of(s)))


def test_times_and_verdicts_come_from_the_sequences_not_the_log():
    problem = load_problem("airplane")
    bad = _unwanted_sequence(problem)
    rows = [_row(problem, BEST, logged_time="999"), _row(problem, bad),
            _row(problem, BEST[:3], finished=False)]
    times, unwanted = bench.recomputed(problem, rows)
    assert times[0] == problem.sequence_time(BEST) == 67.0
    assert times[1] == problem.sequence_time(bad)
    assert math.isnan(times[2])
    assert unwanted.tolist() == [False, True, False]


def test_a_window_gap_counts_its_wanted_finished_episodes_only():
    times = np.array([110.0, 120.0, 90.0, np.nan, 100.0, 105.0])
    unwanted = np.array([False, False, True, False, False, False])
    # episodes 2..5: 120 (wanted), 90 (unwanted: left out), NaN (unfinished), 100
    assert bench.window_gap(times, unwanted, 2, 5, 100.0) == pytest.approx(10.0)
    assert bench.window_gap(times, unwanted, 1, 1, 100.0) == pytest.approx(10.0)
    assert math.isnan(bench.window_gap(times, unwanted, 3, 4, 100.0))  # none wanted
    assert bench.window_gap(times, unwanted, 5, 7, 100.0) is None  # past the run


def test_cumulative_unwanted_counts_the_first_episodes():
    unwanted = np.array([True, False, True, True, False])
    assert bench.cumulative_unwanted(unwanted, 1) == 1
    assert bench.cumulative_unwanted(unwanted, 3) == 2
    assert bench.cumulative_unwanted(unwanted, 5) == 3
    assert bench.cumulative_unwanted(unwanted, 6) is None


def test_trial_metrics_windows_and_seconds_per_episode():
    n = 200
    times = np.full(n, 102.0)
    times[150:] = 100.5
    times[80:100] = 101.0
    unwanted = np.zeros(n, dtype=bool)
    unwanted[[0, 10, 60, 120]] = True
    metrics = bench.trial_metrics(times, unwanted, 100.0, wall_time_s=50.0)
    assert metrics["gap_41_50"] == pytest.approx(2.0)
    assert metrics["gap_81_100"] == pytest.approx(1.0)
    assert metrics["gap_91_100"] == pytest.approx(1.0)
    assert metrics["gap_151_200"] == metrics["gap_last50"] == pytest.approx(0.5)
    assert metrics["gap_last20"] == pytest.approx(0.5)
    assert (metrics["unwanted_50"], metrics["unwanted_100"], metrics["unwanted_200"]) == \
        (2, 3, 4)
    assert metrics["s_per_episode"] == pytest.approx(0.25)
    short = bench.trial_metrics(times[:60], unwanted[:60], 100.0, wall_time_s=6.0)
    assert short["gap_81_100"] is None and short["unwanted_100"] is None
    assert short["gap_last50"] == pytest.approx(2.0)  # episodes 11..60, the unwanted 11th out


def test_seeds_aggregate_to_mean_and_worst_and_a_missing_window_fails():
    seeds = [{"gap": 0.2, "unwanted": 4, "late": None},
             {"gap": 1.0, "unwanted": 10, "late": 1.0},
             {"gap": math.nan, "unwanted": 1, "late": 1.0}]
    summary = bench.aggregate(seeds[:2])
    assert summary["mean"]["gap"] == pytest.approx(0.6)
    assert summary["worst"]["gap"] == 1.0 and summary["worst"]["unwanted"] == 10
    assert summary["mean"]["late"] is None
    with_nan = bench.aggregate(seeds)
    assert math.isnan(with_nan["mean"]["gap"]) and math.isnan(with_nan["worst"]["gap"])
    targets = (bench.Target("gap", 0.7), bench.Target("gap", 0.7, "worst"),
               bench.Target("late", 1.0))
    assert list(bench.verdicts(summary, targets).values()) == [True, False, None]
    assert list(bench.verdicts(with_nan, targets[:1]).values()) == [False]


def test_the_groups_are_the_suites_products_of_their_sizes():
    from hrc_asp.problem.suite import ENTRIES

    assert bench.GROUPS["25-60"].problems[0] == "salbp/roszieg"
    for name, (low, high) in {"25-60": (25, 60), "70-111": (70, 111)}.items():
        problems = bench.GROUPS[name].problems
        assert problems and all(low <= ENTRIES[p].tasks <= high for p in problems)
    airplane = bench.GROUPS["airplane-stochastic"]
    assert (airplane.setting, airplane.seeds, airplane.episodes) == ("stochastic", 20, 300)


@pytest.mark.parametrize(("argv", "words"), [
    (["--problems", "salbp/nowhere"], "unknown problem 'salbp/nowhere'"),
    (["--learners", "model-based,telepathy"], "unknown learner 'telepathy'"),
    (["--seeds", "0"], "expected a positive integer"),
    (["--episodes", "many"], "expected a positive integer"),
    (["--group", "1-2"], "invalid choice"),
])
def test_the_command_line_refuses_bad_arguments(argv, words, capsys):
    with pytest.raises(SystemExit) as exit_info:
        bench.parse_arguments(argv)
    assert exit_info.value.code == 2
    assert words in capsys.readouterr().err


def test_the_group_gives_the_defaults_the_command_line_can_override():
    args = bench.parse_arguments(["--group", "airplane-stochastic", "--seeds", "3"])
    assert (args.problems, args.seeds, args.episodes) == (("airplane",), 3, 300)
    assert bench.parse_arguments([]).learners == ("model-based", "model-based-episode")


def test_the_table_names_each_learners_signal_and_its_verdict():
    seeds = [bench.trial_metrics(np.full(200, 100.4), np.zeros(200, dtype=bool), 100.0, 20.0)]
    summary = bench.aggregate(seeds)
    group = bench.GROUPS["25-60"]
    results = {"salbp/roszieg": {"tasks": 25, "reference": {"against": "optimum"}, "learners": {
        "model-based": {"time_signal": "step", **summary,
                        "pass": bench.verdicts(summary, group.targets)},
        "model-based-episode": {"time_signal": "episode", **summary,
                                "pass": bench.verdicts(summary, group.targets[:1])}}}}
    lines = bench.table(results).splitlines()
    assert lines[2].startswith("| salbp/roszieg | 25 | model-based (step) | optimum | 0.40 (0.40)")
    assert lines[2].endswith("| 0.0/0.0/0.0 | 0.100 (0.100) | pass |")
    assert "| model-based-episode (episode) |" in lines[3]
