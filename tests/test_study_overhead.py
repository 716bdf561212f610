"""What a study computes besides its trials: the exact solution once, no needless enumeration."""

from __future__ import annotations

from collections import Counter

import pytest

from hrc_asp import generate, load_problem
from hrc_asp.cli import main
from hrc_asp.experiments.paper import StudyConfig, figures, run_study
from hrc_asp.experiments.paper.metrics import reference_solution
from hrc_asp.experiments.paper.report import write_report
from hrc_asp.solver import dp

STUDY = ["reproduce", "--algorithms", "random", "--settings", "deterministic", "--seeds", "1",
         "--episodes", "100", "--jobs", "1"]


@pytest.fixture
def solve_calls(monkeypatch):
    """The number of exact-solver runs so far (a list, one entry per call)."""
    calls: list[str] = []
    solve = dp.solve

    def counted(problem, **kwargs):
        calls.append(str(problem))
        return solve(problem, **kwargs)

    monkeypatch.setattr(dp, "solve", counted)
    return calls


@pytest.fixture
def counted(monkeypatch):
    """The problems the distribution figure has counted the sequences of so far (a list)."""
    problems: list[str] = []
    count = figures.sequence_time_counts

    def spy(problem, *args):
        problems.append(problem.name)
        return count(problem, *args)

    monkeypatch.setattr(figures, "sequence_time_counts", spy)
    return problems


@pytest.fixture
def enumerated(monkeypatch):
    """The sequences the distribution figure has enumerated one by one so far (a list)."""
    listed: list[tuple[int, ...]] = []

    def spy(problem, **kwargs):
        for item in dp.enumerate_sequences(problem, **kwargs):
            listed.append(item[0])
            yield item

    if hasattr(figures, "enumerate_sequences"):
        monkeypatch.setattr(figures, "enumerate_sequences", spy)
    return listed


def test_reproduce_runs_the_exact_solver_once(tmp_path, solve_calls, capsys):
    assert main([*STUDY, "--out", str(tmp_path / "run")]) == 0
    assert len(solve_calls) == 1  # the study's check and the report share one solution
    assert (tmp_path / "run" / "figures" / "sequence_times.png").is_file()


def test_a_problem_with_too_many_sequences_is_not_enumerated_for_its_figure(
        tmp_path, monkeypatch, counted, enumerated, capsys):
    monkeypatch.setattr(figures, "MAX_PLOTTED_SEQUENCES", 100)  # the airplane has more
    assert main([*STUDY, "--out", str(tmp_path / "run")]) == 0
    assert counted == [] and enumerated == []  # the solver's count says too many: none listed
    assert not (tmp_path / "run" / "figures" / "sequence_times.png").exists()
    assert "sequence_times" not in (tmp_path / "run" / "report.md").read_text()


def test_the_figure_counts_sequences_by_state_not_one_by_one(tmp_path, counted, enumerated):
    path = figures.distribution_figure(tmp_path / "times.png", load_problem("airplane"))
    assert path is not None and path.stat().st_size > 1000
    assert counted == ["airplane"] and enumerated == []


PROBLEMS = [load_problem("airplane"),  # an adjacency rule
            *(generate(n, seed, n_preferences=rules)
              for n, seed, rules in [(7, 0, 0), (8, 1, 6), (9, 2, 8), (6, 3, 10), (10, 4, 4)])]


def test_sequence_time_counts_are_the_enumerations():
    kinds = {rule.kind for problem in PROBLEMS for rule in problem.preferences}
    assert kinds == {"adjacent", "before", "position"}  # every kind of rule judged
    assert any(problem.constraints.track_last for problem in PROBLEMS)
    for problem in PROBLEMS:
        listed = list(dp.enumerate_sequences(problem))
        times, wanted, unwanted = figures.sequence_time_counts(problem)
        expect_wanted = Counter(t for _, t, u in listed if not u)
        expect_unwanted = Counter(t for _, t, u in listed if u)
        assert list(times) == sorted(expect_wanted.keys() | expect_unwanted.keys())  # same floats
        assert list(wanted) == [expect_wanted[t] for t in times]
        assert list(unwanted) == [expect_unwanted[t] for t in times]
        assert figures.sequence_time_counts(problem, limit=len(listed)) is not None
        assert figures.sequence_time_counts(problem, limit=len(listed) - 1) is None


def test_a_given_reference_is_used_and_equals_the_computed_one(tmp_path, solve_calls):
    config = StudyConfig(algorithms=("random",), settings=("deterministic",), seeds=(0,),
                         episodes=100)
    reference = reference_solution("airplane")
    run_study(config, tmp_path / "given", jobs=1, reference=reference)
    write_report(tmp_path / "given", reference=reference)
    assert len(solve_calls) == 1
    run_study(config, tmp_path / "computed", jobs=1)
    write_report(tmp_path / "computed")
    assert len(solve_calls) == 3  # without one, the study and the report each solve
    for name in ("report.md", "summary.csv", "budget.csv"):
        given = (tmp_path / "given" / name).read_text()
        computed = (tmp_path / "computed" / name).read_text()
        if name == "report.md":  # the wall time differs
            given, computed = ([line for line in text.splitlines() if "Wall time" not in line]
                               for text in (given, computed))
        assert given == computed
