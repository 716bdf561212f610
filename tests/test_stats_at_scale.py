"""``stats`` beyond the DP: a one-line refusal, or sampled estimates labelled as such."""

from __future__ import annotations

import json
import math

import pytest

import hrc_asp
from hrc_asp.cli import main as cli_main
from hrc_asp.errors import ConfigurationError
from hrc_asp.problem.io import problem_to_toml
from hrc_asp.solver import sample_stats


def run(capsys, *argv):
    code = cli_main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_knuth_estimate_is_near_the_exact_statistics(airplane):
    exact = hrc_asp.solve(airplane)
    s = sample_stats(airplane, 3000, seed=1)
    assert abs(s.sequences - exact.sequences) < 4 * s.sequences_standard_error
    assert s.mean_time == pytest.approx(exact.mean_time, abs=0.3)
    assert s.unwanted_fraction == pytest.approx(exact.unwanted_fraction, abs=0.05)
    assert exact.min_time <= s.sampled_min_time <= s.sampled_max_time <= exact.max_time
    assert sample_stats(airplane, 50, seed=1) == sample_stats(airplane, 50, seed=1)
    assert sample_stats(airplane, 50, seed=1) != sample_stats(airplane, 50, seed=2)


def test_a_chain_has_exactly_one_sequence_in_every_sample():
    tasks = [hrc_asp.Task(i, f"t{i}", 1.0, 1, (i - 1,) if i > 1 else ()) for i in range(1, 6)]
    s = sample_stats(hrc_asp.AssemblyProblem("chain", tuple(tasks), 1.0), 10)
    assert (s.sequences, s.sequences_standard_error, s.mean_time) == (1.0, 0.0, 5.0)


def test_counts_beyond_a_float_are_given_as_a_power_of_ten():
    # 180 tasks in any order: 180! (about 10^330.3) sequences, every sample weighs exactly that
    problem = hrc_asp.generate(180, 0, edge_probability=0.0, n_preferences=0)
    s = sample_stats(problem, 3)
    assert s.sequences is None and s.sequences_standard_error == 0.0
    assert s.log10_sequences == pytest.approx(math.lgamma(181) / math.log(10))
    assert math.isfinite(s.mean_time) and s.unwanted_fraction == 0.0


def test_bad_sample_counts_are_refused(airplane):
    with pytest.raises(ConfigurationError, match="samples"):
        sample_stats(airplane, 0)


@pytest.fixture
def large(tmp_path):
    """36 tasks with few precedences: far too large for the DP's default budget."""
    path = tmp_path / "large.toml"
    path.write_text(problem_to_toml(hrc_asp.generate(36, 2, edge_probability=0.03)))
    return path


def test_stats_over_the_budget_refuses_in_one_line_and_says_what_to_do(capsys, large):
    code, out, err = run(capsys, "stats", str(large))
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "--samples" in err and "--memory-limit" in err


def test_stats_samples_are_labelled_estimates(capsys, large):
    code, out, err = run(capsys, "stats", str(large), "--samples", "200", "--seed", "3",
                         "--json")
    doc = json.loads(out)
    assert code == 0 and err == ""
    assert doc["estimate"] is True and doc["samples"] == 200 and doc["seed"] == 3
    assert set(doc["sequences"]) == {"estimate", "standard_error", "log10_estimate"}
    assert set(doc["time"]) == {"mean_estimate", "sampled_min", "sampled_max"}
    assert 0.0 <= doc["unwanted_fraction_estimate"] <= 1.0
    assert math.isfinite(doc["sequences"]["estimate"]) and doc["sequences"]["estimate"] > 1e20
    again = run(capsys, "stats", str(large), "--samples", "200", "--seed", "3", "--json")[1]
    assert again == out
    code, text, _ = run(capsys, "stats", str(large), "--samples", "200")
    assert code == 0 and "ESTIMATES from 200 random sequences" in text
    assert text.count("(est.)") == 3


def test_stats_samples_give_the_exact_answer_where_the_dp_fits(capsys):
    exact = run(capsys, "stats", "airplane", "--json")[1]
    assert run(capsys, "stats", "airplane", "--samples", "10", "--json")[1] == exact


@pytest.mark.parametrize("argv", [
    ["--samples", "0"], ["--samples", "x"], ["--memory-limit", "lots"], ["--seed", "-2"],
])
def test_stats_bad_arguments_exit_2(capsys, argv):
    with pytest.raises(SystemExit) as caught:
        cli_main(["stats", "airplane", *argv])
    assert caught.value.code == 2
    assert "hrc-asp stats: error:" in capsys.readouterr().err
