"""When a trial settles within 1 % of the optimum: hand-computed on synthetic episode series."""

from __future__ import annotations

import numpy as np
import pytest

from hrc_asp.experiments.paper.metrics import (
    SETTLE_WINDOW,
    TrialLog,
    settled_episode,
    summarize,
    trial_metrics,
)
from hrc_asp.experiments.paper.report import markdown_table, summary_csv

OPTIMUM = 100.0


def make_log(times, unwanted=(), unfinished=(), seed=0) -> TrialLog:
    """A trial log from per-episode times; ``unwanted``/``unfinished``: 1-based episodes."""
    times = np.asarray(times, dtype=np.float64)
    flags = np.zeros(times.size, dtype=bool)
    flags[np.asarray(unwanted, dtype=int) - 1] = True
    finished = np.ones(times.size, dtype=bool)
    finished[np.asarray(unfinished, dtype=int) - 1] = False
    return TrialLog("model-based", "deterministic", seed, times, times, flags, finished,
                    np.zeros(times.size, dtype=int))


def optimal_from_35(episodes: int = 200) -> list[float]:
    """Episodes 1-34 at 8 % over the optimum, 35 on at it."""
    return [108.0] * 34 + [OPTIMUM] * (episodes - 34)


def test_a_learner_optimal_from_episode_35_settles_there_not_after_a_hundred():
    # The window of 20 starting at episode e holds 35 - e episodes at 8 %: its mean is
    # 100 + 8 (35 - e) / 20 <= 101 for 35 - e <= 2, so from episode 33 on.
    assert SETTLE_WINDOW == 20
    assert settled_episode(make_log(optimal_from_35()), OPTIMUM) == 33
    assert trial_metrics(make_log(optimal_from_35()), OPTIMUM).settled_episode == 33


def test_every_episode_optimal_settles_at_the_first():
    assert settled_episode(make_log([OPTIMUM] * 20), OPTIMUM) == 1


def test_an_unwanted_or_cut_off_episode_later_means_it_had_not_settled():
    # Unwanted at 40: settled from 41 (the windows from there on are all at the optimum).
    assert settled_episode(make_log(optimal_from_35(), unwanted=[40]), OPTIMUM) == 41
    # An unwanted episode quicker than the optimum does not make a window near either.
    times = optimal_from_35()
    times[59] = 90.0
    assert settled_episode(make_log(times, unwanted=[60]), OPTIMUM) == 61
    assert settled_episode(make_log(optimal_from_35(), unfinished=[60]), OPTIMUM) == 61
    # Fewer than 20 episodes after the last unwanted one (181): not settled within the run.
    assert settled_episode(make_log(optimal_from_35(), unwanted=[181]), OPTIMUM) is None
    assert settled_episode(make_log(optimal_from_35(), unwanted=[180]), OPTIMUM) == 181


def test_one_exploring_episode_passes_a_lasting_gap_does_not():
    times = optimal_from_35()
    times[149] = 110.0  # one episode 10 % off: its windows' mean is 100.5
    assert settled_episode(make_log(times), OPTIMUM) == 33
    times = optimal_from_35()
    times[99:119] = [102.0] * 20  # episodes 100-119 at 2 %
    # The window starting at e (>= 100) holds 120 - e of them: mean 100 + 2 (120 - e) / 20,
    # above 101 for e <= 109; from 110 on it is within.
    assert settled_episode(make_log(times), OPTIMUM) == 110


def test_too_short_or_never_near():
    assert settled_episode(make_log([OPTIMUM] * 19), OPTIMUM) is None
    assert settled_episode(make_log([101.5] * 200), OPTIMUM) is None
    assert settled_episode(make_log([101.0] * 200), OPTIMUM) == 1  # within 1 % exactly


def test_the_report_names_the_settled_column_and_its_definition():
    logs = [make_log(optimal_from_35(), seed=0), make_log(optimal_from_35(), [40], seed=1),
            make_log([103.0] * 200, seed=2)]
    s = summarize(logs, OPTIMUM)[0]
    assert (s.settled_episode, s.settled_seeds) == ((37.0, 4.0), 2)
    table = markdown_table([s], paper=False)
    assert "| settled within 1 % [episode] |" in table and "| 37 ± 4 (2/3) |" in table
    assert "episodes to" not in table
    header = summary_csv([s]).splitlines()[0].split(",")
    assert {"settled_episode_mean", "settled_episode_std", "settled_seeds"} <= set(header)
    assert not any(column.startswith("episodes_to_near") for column in header)
    never = summarize([make_log([103.0] * 200)], OPTIMUM)[0]
    assert "| never (0/1) |" in markdown_table([never], paper=False)


@pytest.mark.parametrize("n", [0, 1, 2])
def test_counted_pluralises(n):
    from hrc_asp.output import counted

    assert counted(n, "seed") == ["0 seeds", "1 seed", "2 seeds"][n]
