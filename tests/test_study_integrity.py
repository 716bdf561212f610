"""What a study run trusts: trial signatures, recorded logs, the reference check, report text."""

from __future__ import annotations

import csv
import dataclasses
import re
import shutil
import warnings

import numpy as np
import pytest

import hrc_asp
from hrc_asp.cli import main
from hrc_asp.errors import SolverLimitError
from hrc_asp.experiments.paper import StudyConfig, Trial, read_trials, run_study
from hrc_asp.experiments.paper.metrics import TrialLog, summarize, trial_metrics
from hrc_asp.experiments.paper.report import markdown_table, summary_csv, write_report
from hrc_asp.experiments.runner import trial_paths
from hrc_asp.policies import get_learner
from hrc_asp.problem.io import load_problem, problem_from_dict, problem_to_dict, problem_to_toml

CONFIG = StudyConfig(algorithms=("qlearning", "random"), settings=("deterministic",),
                     seeds=(0, 1), episodes=150)


def summary_of(folder) -> str:
    """The summary CSV of a run folder's trials (without drawing the figures)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return summary_csv(summarize(read_trials(folder), 67.0))


def logs_of(folder):
    return {p.name: p.read_bytes() for p in sorted((folder / "trials").glob("*.csv"))}


@pytest.fixture(scope="module")
def clean_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean")
    run_study(CONFIG, out, jobs=1)
    return out


@pytest.fixture
def run_copy(clean_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(clean_run, out)
    return out


# ------------------------------------------------------------------ signatures


def test_signature_changes_with_a_learner_default(monkeypatch):
    from hrc_asp.policies.a2c import A2C

    trial = Trial("a2c", "deterministic", 0, 150, "airplane")
    assert "ortho_init" not in trial.hyperparameters  # only the learner's default decides it
    before = trial.signature()
    monkeypatch.setitem(A2C.defaults, "ortho_init", not A2C.defaults["ortho_init"])
    assert trial.signature() != before


def test_signature_changes_with_the_learner_version(monkeypatch):
    trial = CONFIG.trials()[0]
    before = trial.signature()
    learner = get_learner(trial.algorithm)
    monkeypatch.setattr(learner, "version", learner.version + 1)
    assert trial.signature() != before


def test_signature_changes_with_a_trial_hyperparameter():
    trial = CONFIG.trials()[0]
    assert trial.hyperparameters == {}  # the learner's defaults
    assert dataclasses.replace(trial, hyperparameters={"learning_rate": 0.2}).signature() != \
        trial.signature()
    same = {"learning_rate": get_learner(trial.algorithm).defaults["learning_rate"]}
    assert dataclasses.replace(trial, hyperparameters=same).signature() == trial.signature()


# ------------------------------------------------------------------ recorded logs (study)


def test_trial_record_holds_the_logs_length_and_checksum(clean_run):
    import hashlib
    import json

    for trial in CONFIG.trials():
        log, meta = trial_paths(clean_run, trial)
        record = json.loads(meta.read_text())
        assert record["rows"] == 150
        assert record["sha256"] == hashlib.sha256(log.read_bytes()).hexdigest()


def test_truncated_log_is_rerun_and_gives_the_clean_summary(clean_run, run_copy):
    trial = CONFIG.trials()[0]
    log, _ = trial_paths(run_copy, trial)
    lines = log.read_text().splitlines(keepends=True)
    log.write_text("".join(lines[:101]))  # the header and 100 episodes
    assert run_study(CONFIG, run_copy, jobs=1)["ran"] == 1
    assert logs_of(run_copy) == logs_of(clean_run)
    assert summary_of(run_copy) == summary_of(clean_run)


def test_garbage_log_is_rerun_without_a_traceback(clean_run, run_copy):
    log, _ = trial_paths(run_copy, CONFIG.trials()[-1])
    log.write_bytes(b"\x00\xff garbage,\"unterminated\n1,2")
    assert run_study(CONFIG, run_copy, jobs=1)["ran"] == 1
    assert summary_of(run_copy) == summary_of(clean_run)


def test_the_report_ignores_garbage_and_foreign_files_in_one_warning(clean_run, run_copy):
    log, _ = trial_paths(run_copy, CONFIG.trials()[-1])
    log.write_bytes(b"\x00\xff garbage")  # a recorded trial whose log no longer matches
    (run_copy / "trials" / "notes.csv").write_text("a,b\n1,2\n")  # foreign
    header = (run_copy / "trials" / log.name.replace("seed01", "seed00")).read_text()
    (run_copy / "trials" / "copy.csv").write_text(header)  # a trial's columns, no record
    (run_copy / "trials" / "broken.json").write_text("{")
    with pytest.warns(UserWarning) as caught:
        logs = read_trials(run_copy)
    assert len(caught) == 1
    message = str(caught[0].message)
    assert "\n" not in message
    assert all(name in message for name in (log.name, "notes.csv", "copy.csv"))
    assert len(logs) == len(CONFIG.trials()) - 1
    assert {(g.algorithm, g.seed) for g in logs} == {("qlearning", 0), ("qlearning", 1),
                                                     ("random", 0)}
    with pytest.warns(UserWarning, match="ignored 3 file"):
        write_report(run_copy)
    assert "| random | deterministic | 1 |" in (run_copy / "report.md").read_text()


def test_a_run_of_only_unrecorded_logs_is_one_clear_error(run_copy):
    for path in (run_copy / "trials").glob("*.json"):
        path.unlink()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match=r"no trial results.*ignored 4 file"):
            write_report(run_copy)


@pytest.mark.parametrize("text", ["[1]", "{", '{"config": {"problem": 3}}'])
def test_a_malformed_study_record_is_one_clear_error(run_copy, text):
    (run_copy / "study.json").write_text(text)
    with pytest.raises(ValueError, match=r"study\.json: not a study record"):
        write_report(run_copy)


def test_a_record_from_before_checksums_is_read_when_its_length_agrees(run_copy):
    import json

    first, second = CONFIG.trials()[:2]
    for trial in (first, second):  # as written before logs were checksummed
        _, meta = trial_paths(run_copy, trial)
        record = json.loads(meta.read_text())
        meta.write_text(json.dumps({k: v for k, v in record.items()
                                    if k not in ("rows", "sha256")}))
    log, _ = trial_paths(run_copy, second)
    log.write_text("".join(log.read_text().splitlines(keepends=True)[:101]))
    with pytest.warns(UserWarning, match=log.name):
        logs = read_trials(run_copy)
    assert len(logs) == len(CONFIG.trials()) - 1
    assert not any(g.algorithm == second.algorithm and g.seed == second.seed for g in logs)


def test_a_clean_run_reads_without_warnings(clean_run):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(read_trials(clean_run)) == len(CONFIG.trials())


# ------------------------------------------------------------------ the reference check


def test_a_problem_too_large_for_the_solver_fails_before_any_trial(tmp_path, monkeypatch,
                                                                    capsys):
    path = tmp_path / "big.toml"
    path.write_text(problem_to_toml(hrc_asp.generate(25, seed=0, edge_probability=0)))
    asked = []

    def refuse(problem, *args, **kwargs):
        asked.append(problem.n_tasks)
        raise SolverLimitError(f"{problem.name}: too many states for the exact solver")

    def no_training(*args, **kwargs):
        raise AssertionError("a trial started before the reference optimum was checked")

    monkeypatch.setattr("hrc_asp.solver.dp.solve", refuse)
    monkeypatch.setattr("hrc_asp.experiments.paper.run.run_trial", no_training)
    config = StudyConfig(algorithms=("random",), settings=("deterministic",), seeds=(0,),
                         episodes=100, problem=str(path))
    with pytest.raises(SolverLimitError):
        run_study(config, tmp_path / "run", jobs=1)
    assert asked == [25]
    code = main(["reproduce", "--problem", str(path), "--algorithms", "random", "--seeds", "1",
                 "--episodes", "100", "--settings", "deterministic", "--out",
                 str(tmp_path / "cli"), "--jobs", "1"])
    err = capsys.readouterr().err
    assert code == 2 and "too many states" in err and "Traceback" not in err
    assert not list(tmp_path.glob("*/trials/*"))


# ------------------------------------------------------------------ final window


def test_final_window_reports_unwanted_and_the_wanted_time_the_gap_uses():
    optimum = 67.0
    times = np.array([70.0] * 100 + [67.5] * 90 + [60.0] * 10)  # 60.0: unwanted, quicker
    unwanted = np.zeros(times.size, dtype=bool)
    unwanted[-10:] = True
    unwanted[3] = True
    finished = np.ones(times.size, dtype=bool)
    log = TrialLog("x", "deterministic", 0, times, times, unwanted, finished,
                   np.zeros(times.size, dtype=int))
    m = trial_metrics(log, optimum)
    assert m.final_time == pytest.approx((90 * 67.5 + 10 * 60.0) / 100)  # all finished
    assert m.final_unwanted == 10
    assert m.final_wanted_time == pytest.approx(67.5)
    assert m.gap_percent == pytest.approx(100 * 0.5 / 67)  # of the wanted time, never < 0
    assert m.unwanted == 11
    s = summarize([log, log], optimum)[0]
    assert s.final_unwanted == (10.0, 0.0) and s.final_wanted_time == (pytest.approx(67.5), 0)
    table = markdown_table([s])
    assert "unwanted in last 100" in table and "final time, wanted [t.u.]" in table
    assert "| 66.75 ± 0.00 | 10.0 ± 0.0 | 67.50 ± 0.00 | 0.75 ± 0.00 |" in table
    header = summary_csv([s]).splitlines()[0].split(",")
    assert {"final_unwanted_mean", "final_wanted_time_mean"} <= set(header)


def test_final_window_without_a_wanted_episode_has_no_gap():
    times = np.full(150, 60.0)
    flags = np.ones(150, dtype=bool)
    log = TrialLog("x", "deterministic", 0, times, times, flags, flags, np.zeros(150, int))
    m = trial_metrics(log, 67.0)
    assert m.final_unwanted == 100 and np.isnan(m.final_wanted_time) and np.isnan(m.gap_percent)
    assert "| - |" in markdown_table(summarize([log], 67.0))


# ------------------------------------------------------------------ hostile names

#: Markdown that would show a remote image, an HTML tag and a heading, and a mathtext error in
#: a figure title (the loader refuses control characters; fileio's tests cover those).
HOSTILE = "evil ![x](http://example.invalid/x.png) <img src=x> | # Title $\\nope{$ \u202e"


def hostile_problem(tmp_path):
    document = problem_to_dict(load_problem("airplane"))
    document["problem"]["name"] = HOSTILE
    path = tmp_path / "hostile.toml"
    path.write_text(problem_to_toml(problem_from_dict(document)))
    return path


def assert_inert(text: str) -> None:
    """The hostile name shows as text: no escape sequence, line break, image or HTML tag."""
    assert "![x]" not in text and "(http://example.invalid" not in text
    assert re.search(r"(?<!\\)<img", text) is None and "\u202e" not in text
    title = text.splitlines()[0]
    assert " \\| \\# Title" in title and title.count("|") == 1  # one heading, no table cell


def test_a_hostile_problem_name_is_escaped_in_the_study_report(tmp_path):
    config = StudyConfig(algorithms=("random",), settings=("deterministic",), seeds=(0,),
                         episodes=100, problem=str(hostile_problem(tmp_path)))
    run_study(config, tmp_path / "run", jobs=1)
    text = write_report(tmp_path / "run").read_text()
    title = text.splitlines()[0]
    assert title.startswith("# Study report: evil") and "http" in title  # shown, as text
    assert_inert(text)


def test_hrc_report_escapes_a_hostile_problem_name(hrc_run):
    from hrc_asp.experiments.teams import write_hrc_report

    _, out, _ = hrc_run
    text = write_hrc_report(out).read_text()
    assert text.splitlines()[0].startswith("# Human-robot study: evil")
    assert_inert(text)


# ------------------------------------------------------------------ the HRC study


@pytest.fixture(scope="module")
def hrc_run(tmp_path_factory):
    from hrc_asp.experiments.teams import HRCStudyConfig, run_hrc_study

    folder = tmp_path_factory.mktemp("hrc")
    config = HRCStudyConfig(problem=str(hostile_problem(folder)), seeds=(0,), robot_steps=64,
                            joint_steps=64, episodes=2)
    out = folder / "clean"
    run_hrc_study(config, out, jobs=1)
    return config, out, folder


def hrc_copy(hrc_run, tmp_path):
    _, clean, _ = hrc_run
    out = tmp_path / "hrc"
    shutil.copytree(clean, out)
    return out


def test_hrc_log_records_conflicts_and_its_checksum(hrc_run):
    import hashlib
    import json

    from hrc_asp.experiments.teams import METHODS, summarize_hrc

    _, out, _ = hrc_run
    with (out / "trials" / "seed00.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2 * len(METHODS)
    assert all(int(r["conflicts"]) >= 0 for r in rows)
    record = json.loads((out / "trials" / "seed00.json").read_text())
    assert record["rows"] == len(rows)
    assert record["sha256"] == hashlib.sha256(
        (out / "trials" / "seed00.csv").read_bytes()).hexdigest()
    assert all("conflicts" in r for r in summarize_hrc(rows))


def test_hrc_truncated_log_is_rerun(hrc_run, tmp_path, monkeypatch):
    from hrc_asp.experiments import teams

    config, clean, _ = hrc_run
    out = hrc_copy(hrc_run, tmp_path)
    assert teams.is_complete(out, config, 0)
    log = out / "trials" / "seed00.csv"
    log.write_text("".join(log.read_text().splitlines(keepends=True)[:4]))
    assert not teams.is_complete(out, config, 0)
    with pytest.warns(UserWarning, match="seed00.csv"):
        assert teams.read_results(out, (0,)) == []
    rerun = []  # the rerun itself: a seed's trial is deterministic (test_hrc_training)

    def run_seed(trial, out):
        rerun.append(trial.seed)
        shutil.copytree(clean / "trials", out / "trials", dirs_exist_ok=True)
        return {}

    monkeypatch.setattr("hrc_asp.experiments.teams.run.run_seed", run_seed)
    assert teams.run_hrc_study(config, out, jobs=1)["ran"] == 1 and rerun == [0]
    assert teams.read_results(out, (0,)) == teams.read_results(clean, (0,))


@pytest.mark.parametrize("damage", ["garbage", "foreign"])
def test_hrc_garbage_or_foreign_files_are_not_trusted(hrc_run, tmp_path, damage):
    from hrc_asp.experiments import teams

    config, clean, _ = hrc_run
    out = hrc_copy(hrc_run, tmp_path)
    if damage == "garbage":
        (out / "trials" / "seed00.csv").write_bytes(b"\x00\xff garbage,\"x\n")
        assert not teams.is_complete(out, config, 0)
        with pytest.warns(UserWarning, match="seed00.csv"):
            assert teams.read_results(out, (0,)) == []
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # one line: the error names what it left out
            with pytest.raises(ValueError, match=r"no HRC trial results.*ignored 1 .*seed00\.csv"):
                teams.write_hrc_report(out)
    else:
        (out / "trials" / "seed01.csv").write_text("a,b\n1,2\n")  # no record of its own
        (out / "trials" / "seed02.json").write_text("[1]")
        (out / "trials" / "notes.csv").write_text("x\n")
        assert teams.is_complete(out, config, 0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rows = teams.read_results(out, (0, 1, 2))
        assert rows == teams.read_results(clean, (0,))
