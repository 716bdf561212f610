"""What a study computes besides its trials: the exact solution once, no needless enumeration."""

from __future__ import annotations

import pytest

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
def enumerated(monkeypatch):
    """The sequences the distribution figure has enumerated so far (a list)."""
    listed: list[tuple[int, ...]] = []
    enumerate_sequences = figures.enumerate_sequences

    def counted(problem, **kwargs):
        for item in enumerate_sequences(problem, **kwargs):
            listed.append(item[0])
            yield item

    monkeypatch.setattr(figures, "enumerate_sequences", counted)
    return listed


def test_reproduce_runs_the_exact_solver_once(tmp_path, solve_calls, capsys):
    assert main([*STUDY, "--out", str(tmp_path / "run")]) == 0
    assert len(solve_calls) == 1  # the study's check and the report share one solution
    assert (tmp_path / "run" / "figures" / "sequence_times.png").is_file()


def test_a_problem_with_too_many_sequences_is_not_enumerated_for_its_figure(
        tmp_path, monkeypatch, enumerated, capsys):
    monkeypatch.setattr(figures, "MAX_PLOTTED_SEQUENCES", 100)  # the airplane has more
    assert main([*STUDY, "--out", str(tmp_path / "run")]) == 0
    assert enumerated == []  # the solver's count says there are too many: none listed
    assert not (tmp_path / "run" / "figures" / "sequence_times.png").exists()
    assert "sequence_times" not in (tmp_path / "run" / "report.md").read_text()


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
