"""The scaling study (``hrc-asp scale``): folder layout, report numbers, resume, determinism,
CP-SAT references shown as bounds, and bad input (on tiny studies)."""

from __future__ import annotations

import csv
import functools
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from hrc_asp.cli import main
from hrc_asp.errors import ConfigurationError, StudyError
from hrc_asp.experiments import scaling
from hrc_asp.experiments.paper import read_trial
from hrc_asp.experiments.paper.metrics import trial_metrics
from hrc_asp.experiments.scaling import (
    ScalingConfig,
    problem_path,
    reference_value,
    references,
    run_scaling,
    size_folder,
)
from hrc_asp.experiments.scaling.references import reference_matches
from hrc_asp.experiments.scaling.report import write_scaling_report
from hrc_asp.problem.generator import generate
from hrc_asp.problem.io import load_problem, problem_to_toml
from hrc_asp.problem.validation import MAX_TASKS
from hrc_asp.solver import solve

TINY = ScalingConfig(learners=("greedy", "qlearning"), sizes=(6, 8), seeds=(0, 1),
                     episodes=150, workers=1)


def trial_logs(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes()
            for p in sorted(out.glob("tasks-*/trials/*.csv"))}


def csv_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("scaling") / "run"
    facts = run_scaling(TINY, out, jobs=1)
    assert facts["ran"] == facts["trials"] == 2 * 2 * 2
    assert facts["references_solved"] == 2
    write_scaling_report(out)
    return out


def test_run_folder_holds_problems_references_and_trials(tiny_run, tmp_path, capsys):
    record = json.loads((tiny_run / "scaling.json").read_text())
    assert record["config"]["sizes"] == [6, 8]
    for size, problem in zip((6, 8), record["problems"], strict=True):
        folder = size_folder(tiny_run, size)
        assert problem["folder"] == folder.name == f"tasks-{size:02d}"
        assert problem["arguments"] == {"n_tasks": size, "seed": 0}
        # The recorded command prints the very file the study ran on.
        assert main(["generate", "--structure", "product", "--tasks", str(size), "--seed", "0",
                     "--out", str(tmp_path / "p.toml")]) == 0
        assert problem["command"].endswith(f"--tasks {size} --seed 0")
        assert (tmp_path / "p.toml").read_bytes() == problem_path(tiny_run, size).read_bytes()
        reference = json.loads((folder / "reference.json").read_text())["reference"]
        assert reference["method"] == "dp" and reference["optimal"] is True
        assert reference["lower_bound"] == reference["time"] == \
            solve(load_problem(problem_path(tiny_run, size))).best_wanted_time
        assert problem["reference"] == reference
        names = sorted(p.name for p in (folder / "trials").iterdir())
        assert names == sorted(f"{a}-deterministic-seed0{s}.{kind}" for a in TINY.learners
                               for s in (0, 1) for kind in ("csv", "json"))
        assert json.loads((folder / "study.json").read_text())["trials"] == 4
    for name in ("report.md", "scaling.csv", "trials.csv", "figures/gap.png",
                 "figures/wall_time.png"):
        assert (tiny_run / name).stat().st_size > 0


def settled_episode(times: list[float], unwanted: list[bool], optimum: float) -> int | None:
    """First episode (1-based) from which on every episode is wanted and every 20 consecutive
    ones average within 1 % (written out; every episode here is finished)."""
    for start in range(len(times) - 20 + 1):
        if not any(unwanted[start:]) and all(
                sum(times[s:s + 20]) / 20 <= optimum * 1.01
                for s in range(start, len(times) - 20 + 1)):
            return start + 1
    return None


def test_report_numbers_agree_with_the_trial_logs(tiny_run):
    table = {(r["learner"], int(r["tasks"])): r for r in csv_rows(tiny_run / "scaling.csv")}
    assert len(table) == 4
    per_trial = {(r["learner"], int(r["tasks"]), int(r["seed"])): r
                 for r in csv_rows(tiny_run / "trials.csv")}
    assert len(per_trial) == 8
    report = (tiny_run / "report.md").read_text()
    reached_somewhere = never_somewhere = False
    for size in (6, 8):
        folder = size_folder(tiny_run, size)
        optimum = solve(load_problem(problem_path(tiny_run, size))).best_wanted_time
        for learner in TINY.learners:
            gaps, unwanted, walls, reach = [], [], [], []
            for seed in (0, 1):
                log = folder / "trials" / f"{learner}-deterministic-seed0{seed}.csv"
                rows = csv_rows(log)
                assert len(rows) == 150 and all(r["finished"] == "True" for r in rows)
                times = [float(r["deterministic_time"]) for r in rows]
                wanted = [t for t, r in zip(times[-100:], rows[-100:], strict=True)
                          if r["unwanted"] == "False"]
                gaps.append(100 * (sum(wanted) / len(wanted) - optimum) / optimum)
                unwanted.append(sum(r["unwanted"] == "True" for r in rows))
                walls.append(json.loads(log.with_suffix(".json").read_text())["wall_time_s"])
                reach.append(settled_episode(times, [r["unwanted"] == "True" for r in rows],
                                             optimum))
                one = per_trial[(learner, size, seed)]
                assert (int(one["episodes"]), one["against"], float(one["reference_time"])) == (
                    150, "optimum", optimum)
                assert float(one["gap_percent"]) == pytest.approx(gaps[-1], rel=1e-5)
                assert int(one["unwanted"]) == unwanted[-1]
                assert float(one["wall_time_s"]) == pytest.approx(walls[-1], abs=1e-3)
                assert one["settled_episode"] == ("" if reach[-1] is None else str(reach[-1]))
            row = table[(learner, size)]
            assert row["against"] == "optimum" and float(row["reference_time"]) == optimum
            assert float(row["gap_percent_mean"]) == pytest.approx(np.mean(gaps), abs=1e-9)
            assert float(row["gap_percent_std"]) == pytest.approx(np.std(gaps), abs=1e-9)
            assert float(row["unwanted_mean"]) == pytest.approx(np.mean(unwanted))
            assert float(row["wall_time_s_mean"]) == pytest.approx(np.mean(walls))
            reached = [e for e in reach if e is not None]
            assert int(row["settled_seeds"]) == len(reached)
            if reached:
                reached_somewhere = True
                assert float(row["settled_episode_mean"]) == pytest.approx(np.mean(reached))
            else:
                never_somewhere = True
                assert math.isnan(float(row["settled_episode_mean"]))
            gap = f"{np.mean(gaps):.2f} ± {np.std(gaps):.2f}"
            assert f"| {learner} | {size} | 2 | 150 | optimum | {gap} | = |" in report
    assert reached_somewhere and never_somewhere  # both kinds of cell are checked


def test_resume_reruns_only_the_missing_trial(tiny_run, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(tiny_run, out)
    before = trial_logs(out)
    lost = size_folder(out, 8) / "trials" / "qlearning-deterministic-seed01.csv"
    lost.unlink()
    ran = []
    facts = run_scaling(TINY, out, jobs=1,
                        on_done=lambda trial, record: record and ran.append(trial))
    assert [(Path(t.problem).parent.name, t.name) for t in ran] == \
        [("tasks-08", "qlearning-deterministic-seed01")]
    assert facts["ran"] == 1 and facts["references_solved"] == 0
    assert trial_logs(out) == before
    # The command line resumes the same way: nothing left to do, the report is rewritten.
    (out / "report.md").unlink()
    assert main(["scale", "--learners", "greedy,qlearning", "--sizes", "8,6", "--seeds", "2",
                 "--episodes", "150", "--workers", "1", "--jobs", "1", "--out", str(out)]) == 0
    assert "ran 0 trials" in capsys.readouterr().out
    assert (out / "report.md").is_file()


def test_same_command_gives_identical_trial_logs(tiny_run, tmp_path):
    run_scaling(TINY, tmp_path / "again", jobs=1)
    again = trial_logs(tmp_path / "again")
    assert len(again) == 8 and again == trial_logs(tiny_run)


def test_cpsat_reference_is_a_bound_and_the_report_says_so(tmp_path, monkeypatch):
    # A 1 MB DP budget keeps the 6-task problem on the DP (about 3 kB) and sends the 24-task
    # one (about 9 MB) to CP-SAT. CP-SAT stops on a deterministic work limit, not the clock, so
    # any machine sees the same answer: a sequence (189.5) and a bound several percent below it.
    monkeypatch.setattr(references, "solve_reference",
                        functools.partial(references.solve_reference, deterministic_limit=0.2))
    config = ScalingConfig(learners=("greedy", "qlearning"), sizes=(6, 24), seeds=(0,),
                           episodes=100, time_limit=60, memory_limit=1_000_000, workers=1)
    out = tmp_path / "run"
    run_scaling(config, out, jobs=1)
    small, large = (json.loads((size_folder(out, s) / "reference.json").read_text())
                    ["reference"] for s in (6, 24))
    assert small["method"] == "dp" and small["optimal"] is True
    assert large["method"] == "cp-sat" and large["optimal"] is False
    optimum = solve(load_problem(problem_path(out, 24))).best_wanted_time  # the DP's
    assert large["lower_bound"] <= optimum <= large["time"]
    assert large["lower_bound"] < large["time"]
    write_scaling_report(out)
    table = {(r["learner"], int(r["tasks"])): r for r in csv_rows(out / "scaling.csv")}
    assert table[("greedy", 6)]["against"] == "optimum"
    report = (out / "report.md").read_text()
    assert f"**bound {large['lower_bound']:g}**" in report
    assert "upper bound on the true gap" in report
    for learner in config.learners:
        row = table[(learner, 24)]
        assert row["against"] == "bound"
        assert float(row["reference_time"]) == large["lower_bound"]
        log = read_trial(size_folder(out, 24) / "trials" / f"{learner}-deterministic-seed00.csv")
        to_bound = float(row["gap_percent_mean"])
        assert to_bound == pytest.approx(trial_metrics(log, large["lower_bound"]).gap_percent)
        # The true gap lies between the gap to the best found sequence and the gap to the bound.
        true_gap = trial_metrics(log, optimum).gap_percent
        assert float(row["gap_to_best_found_mean"]) <= true_gap <= to_bound
        assert f"| {learner} | 24 | 1 | {config.episodes} | bound | ≤ {to_bound:.2f} ± 0.00 |" \
            in report


def test_references_are_reused_only_when_they_still_hold():
    settings = {"time_limit": 300.0, "memory_limit": 1, "workers": 0, "seed": 0}
    other = {**settings, "time_limit": 600.0}
    bound = {"problem_sha256": "a", "solver": settings,
             "reference": {"optimal": False, "time": 10.0, "lower_bound": 9.0}}
    exact = {**bound, "reference": {"optimal": True, "time": 10.0, "lower_bound": 10.0}}
    assert reference_matches(bound, "a", settings)
    assert not reference_matches(bound, "a", other)  # a longer search may bound it better
    assert reference_matches(exact, "a", other)  # nothing beats a proven optimum
    assert not reference_matches(exact, "b", settings)  # another problem file
    assert not reference_matches(None, "a", settings)
    assert reference_value(bound["reference"]) == 9.0
    assert reference_value(exact["reference"]) == 10.0
    assert reference_value({"optimal": False, "time": None, "lower_bound": 0.0}) is None
    assert reference_value({"optimal": True, "time": None, "lower_bound": None}) is None


def test_a_folder_without_a_scaling_record_is_refused(tmp_path):
    with pytest.raises(StudyError, match="not a scaling study"):
        write_scaling_report(tmp_path)


@pytest.mark.parametrize("config", [
    {"sizes": ()}, {"sizes": (1,)}, {"sizes": (MAX_TASKS + 1,)}, {"sizes": (8, 8)}, {"seeds": ()},
    {"learners": ("nope",)}, {"episodes": 99}, {"problem_seed": -1}, {"time_limit": 0},
    {"memory_limit": 0}, {"workers": -1}, {"max_episodes": {"nope": 200}},
    {"max_episodes": {"greedy": 99}}, {"max_episodes": {"greedy": 2.5e3}},
    {"hyperparameters": {"model-based": {"nope": 1}}}, {"hyperparameters": {"nope": {}}},
    {"hyperparameters": {"qlearning": 0.3}},
    {"hyperparameters": {"model-based": {"max_states": "2,000"}}},
    {"hyperparameters": {"model-based": {"max_states": 1.5}}},
    {"hyperparameters": {"model-based": {"max_states": True}}},
    {"hyperparameters": {"qlearning": {"learning_rate": "fast"}}},
    {"hyperparameters": {"greedy": {"foo": 1}}},
])
def test_bad_configurations_are_refused(config):
    with pytest.raises(ConfigurationError):
        ScalingConfig(**config)


def test_a_time_limit_too_large_is_told_the_maximum():
    with pytest.raises(ConfigurationError, match="below 10,000,000"):
        ScalingConfig(time_limit=1e7)


@pytest.mark.parametrize("argv", [
    ["--sizes", "1"], ["--sizes", "501"], ["--sizes", "8,x"], ["--sizes", ","],
    ["--seeds", "0"], ["--episodes", "0"], ["--problem-seed", "-1"], ["--time-limit", "0"],
    ["--memory-limit", "lots"], ["--jobs", "0"], ["--workers", "-1"],
    ["--max-episodes", "greedy"], ["--max-episodes", "greedy=50"], ["--max-episodes", "x=200"],
    ["--set", "greedy"], ["--set", "nope.x=1"], ["--set", "qlearning=1"],
    ["--set", "model-based.max_states=2,000"], ["--set", "dqn.net_arch=[64, 64"],
    ["--set", "dqn.gamma="], ["--max-episodes", "greedy=200,greedy=300"],
    ["--max-episodes", "greedy=200,none"],
])
def test_bad_arguments_are_usage_errors(argv, capsys, tmp_path):
    with pytest.raises(SystemExit) as caught:
        main(["scale", *argv, "--out", str(tmp_path / "run")])
    assert caught.value.code == 2
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert "Traceback" not in err and lines[0].startswith("usage: hrc-asp scale")
    assert [line for line in lines if ": error: " in line] == [lines[-1]]
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(("argv", "message"), [
    (["--learners", "greedy,nope"], "unknown algorithm 'nope'"),
    (["--episodes", "50"], "episodes must be an integer of at least 100 (the report averages "
                           "the last 100), got 50"),
    (["--address", "127.0.0.1:6379"], "an address is for the Ray backend only"),
    (["--set", "model-based.nope=1"], "unknown model-based hyperparameter 'nope'"),
    (["--set", "model-based.max_states=1.5"], "must be of the type of its default"),
    (["--set", "greedy.foo=1"], "greedy takes no hyperparameters"),
    (["--set", "dqn.gamma=0.9", "--set", "dqn.gamma=0.8"], "--set dqn.gamma is given twice"),
])
def test_bad_values_are_one_line_errors(argv, message, capsys, tmp_path):
    assert main(["scale", *argv, "--out", str(tmp_path / "run")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1
    assert err.startswith("hrc-asp: error: ") and message in err
    assert not (tmp_path / "run").exists()


def test_episode_caps_and_hyperparameters_reach_each_trial_and_its_signature(tmp_path):
    config = ScalingConfig(learners=("greedy", "qlearning"), sizes=(6,), seeds=(0,),
                           episodes=150, max_episodes={"qlearning": 120, "dqn": 100},
                           hyperparameters={"qlearning": {"learning_rate": 0.05}})
    references.write_problem(config, tmp_path, 6)  # a signature holds the problem
    trials = {t.algorithm: t for t in config.trials(6, tmp_path)}
    assert trials["greedy"].episodes == 150 and trials["qlearning"].episodes == 120
    assert config.episodes_of("qlearning") == 120 and config.episodes_of("greedy") == 150
    facts = trials["qlearning"].signature_facts()
    assert facts["episodes"] == 120 and facts["hyperparameters"]["learning_rate"] == 0.05
    # the other study hyperparameters stay as the learner's TOML gives them
    assert facts["hyperparameters"]["epsilon_decay_fraction"] == 0.6
    same_cap = {"qlearning": 120}
    plain, tuned = (ScalingConfig(learners=("qlearning",), sizes=(6,), seeds=(0,),
                                  episodes=150, max_episodes=same_cap, hyperparameters=given)
                    for given in ({}, {"qlearning": {"learning_rate": 0.05}}))
    assert plain.trials(6, tmp_path)[0].signature() != tuned.trials(6, tmp_path)[0].signature()
    assert tuned.trials(6, tmp_path)[0].signature() == trials["qlearning"].signature()
    # a cap above the study's episodes changes nothing
    assert ScalingConfig(learners=("greedy",), sizes=(6,), seeds=(0,), episodes=150,
                         max_episodes={"greedy": 500}).trials(6, tmp_path)[0].episodes == 150
    # the defaults: the model-based learner capped, planning with its own defaults
    default = ScalingConfig()
    assert default.episodes_of("model-based") == 1000 < default.episodes
    assert "model-based" not in default.hyperparameters


def test_scale_command_caps_a_learner_and_records_its_settings(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["scale", "--learners", "greedy,qlearning", "--sizes", "6", "--seeds", "1",
                 "--episodes", "150", "--max-episodes", "greedy=100", "--set",
                 "qlearning.learning_rate=0.05", "--workers", "1", "--jobs", "1",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    logs = {path.name: len(csv_rows(path)) for path in out.glob("tasks-06/trials/*.csv")}
    assert logs == {"greedy-deterministic-seed00.csv": 100,
                    "qlearning-deterministic-seed00.csv": 150}
    config = json.loads((out / "scaling.json").read_text())["config"]
    assert config["max_episodes"] == {"model-based": 1000, "model-based-episode": 1000,
                                      "greedy": 100}  # over the caps
    assert config["hyperparameters"]["qlearning"] == {"learning_rate": 0.05}
    assert "model-based" not in config["hyperparameters"]
    report = (out / "report.md").read_text()
    assert "150 episodes per trial (greedy 100)" in report
    assert "`learning_rate = 0.05`" in report and "`max_states = 2000`" not in report
    assert "| greedy | 6 | 1 | 100 | optimum |" in report


@pytest.mark.parametrize(("argv", "caps"), [
    ([], {"model-based": 1000, "model-based-episode": 1000}),
    (["--max-episodes", "greedy=200"], {"model-based": 1000, "model-based-episode": 1000,
                                        "greedy": 200}),
    (["--max-episodes", "model-based=none"], {"model-based-episode": 1000}),
    (["--max-episodes", "none"], {}),
    (["--max-episodes", "none", "--max-episodes", "dqn=300"], {"dqn": 300}),
    (["--max-episodes", "model-based=2000,dqn=300"], {"model-based": 2000,
                                                       "model-based-episode": 1000, "dqn": 300}),
])
def test_max_episodes_changes_the_study_caps(argv, caps, monkeypatch, tmp_path):
    seen = {}
    monkeypatch.setattr(scaling, "run_scaling",
                        lambda config, *a, **k: seen.setdefault("config", config) and 1 / 0)
    with pytest.raises(ZeroDivisionError):
        main(["scale", *argv, "--out", str(tmp_path / "run")])
    assert seen["config"].max_episodes == caps


def test_a_record_from_before_the_learner_settings_reads_as_uncapped():
    record = {"config": {"learners": ["model-based"], "sizes": [8], "seeds": [0],
                         "episodes": 10_000, "problem_seed": 0, "time_limit": 300.0,
                         "memory_limit": 2**31, "workers": 0}}
    config = scaling.config_from_record(record)
    assert config.max_episodes == {} and config.hyperparameters == {}
    assert config.episodes_of("model-based") == 10_000


def test_plot_redraws_a_scaling_report_from_its_folder(tiny_run, tmp_path, capsys):
    copy = tmp_path / "copy"
    shutil.copytree(tiny_run, copy)
    before = {name: (copy / name).read_bytes()
              for name in ("report.md", "scaling.csv", "trials.csv")}
    for name in before:
        (copy / name).unlink()
    assert main(["plot", str(copy)]) == 0
    assert capsys.readouterr().out.strip() == f"report: {copy / 'report.md'}"
    assert {name: (copy / name).read_bytes() for name in before} == before
    assert (copy / "figures" / "gap.png").is_file()
    assert main(["plot", str(copy), "--problem", "airplane"]) == 2
    assert "records its own problems" in capsys.readouterr().err
    (copy / "scaling.json").write_text("[]")
    assert main(["plot", str(copy)]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "not a scaling study" in err


def test_unwanted_share_is_counted_or_estimated_and_reported(tiny_run, monkeypatch):
    from hrc_asp.solver.sampling import sample_stats

    report = (tiny_run / "report.md").read_text()
    for size in (6, 8):
        path = problem_path(tiny_run, size)
        counts = solve(load_problem(path))
        share = references.unwanted_share(path)
        assert share == {"fraction": 1 - counts.wanted_sequences / counts.sequences,
                         "exact": True}
        assert f"| {size} | product\\-{size}\\-0 | {100 * share['fraction']:.2f} | dp |" in report
    monkeypatch.setattr(references, "SHARE_EXACT_MEMORY", 1)  # the DP does not fit: sampled
    path = problem_path(tiny_run, 8)
    sampled = references.unwanted_share(path)
    assert sampled == {"fraction": sample_stats(load_problem(path), 2000, 0).unwanted_fraction,
                       "exact": False, "samples": 2000}
    assert references.unwanted_share(path) == sampled  # seeded: the same every time


def test_unwanted_share_beyond_the_dp_is_estimated(tmp_path):
    # 70 tasks: the DP's done-sets are 64-bit masks, so the share is sampled (the report of
    # a study at product size failed here)
    path = tmp_path / "problem.toml"
    path.write_text(problem_to_toml(generate(70, 0, n_preferences=1)), encoding="utf-8")
    share = references.unwanted_share(path)
    assert share["exact"] is False and 0.0 <= share["fraction"] <= 1.0


def test_gap_figure_marks_rows_without_a_gap(tiny_run, tmp_path, monkeypatch):
    import dataclasses

    from hrc_asp.experiments.scaling import report as scaling_report

    _, rows, _ = scaling_report.collect(tiny_run)
    blank = dataclasses.replace(rows[0], summary=dataclasses.replace(
        rows[0].summary, gap_percent=(math.nan, math.nan)))
    drawn = {}
    monkeypatch.setattr(scaling_report, "_save", lambda fig, path: drawn.setdefault("fig", fig))
    scaling_report.gap_figure(tmp_path / "gap.png", [blank, *rows[1:]])
    (ax,) = drawn["fig"].axes
    crosses = [line for line in ax.lines if line.get_marker() == "x"]
    assert len(crosses) == 1 and crosses[0].get_xdata()[0] == blank.tasks
    assert crosses[0].get_ydata()[0] == ax.get_ylim()[1]  # on the top edge
    scaling_report.plt.close(drawn["fig"])


@pytest.mark.parametrize(("given", "ok"), [
    ({"steps": 3}, True), ({"rate": 1}, True), ({"rate": 0.5}, True), ({"flag": False}, True),
    ({"arch": [32, 32]}, True), ({"arch": (32,)}, True), ({"mode": "episode"}, True),
    ({"limit": "anything"}, True), ({"steps": 3.0}, False), ({"steps": True}, False),
    ({"rate": "fast"}, False), ({"rate": True}, False), ({"flag": 1}, False),
    ({"arch": 32}, False), ({"mode": 1}, False),
])
def test_every_trainer_refuses_a_hyperparameter_of_the_wrong_type(given, ok):
    from hrc_asp.policies.base import merge_hyperparameters

    defaults = {"steps": 8, "rate": 1e-3, "flag": True, "arch": [64], "mode": "step",
                "limit": None}
    if ok:
        assert merge_hyperparameters("x", defaults, given) == {**defaults, **given}
    else:
        with pytest.raises(ConfigurationError, match="must be of the type of its default"):
            merge_hyperparameters("x", defaults, given)


# ------------------------------------------------------- both model-based time signals


def test_the_study_runs_both_model_based_signals_and_the_report_names_them(tmp_path):
    import hrc_asp
    from hrc_asp.policies import get_learner

    config = ScalingConfig(learners=("model-based", "model-based-episode"), sizes=(6,),
                           seeds=(0,), episodes=100, workers=1)
    out = tmp_path / "run"
    run_scaling(config, out, jobs=1)
    report = write_scaling_report(out).read_text()
    logs = {path.stem.split("-deterministic")[0]: csv_rows(path)
        for path in sorted(out.glob("tasks-06/trials/*.csv"))}
    assert set(logs) == {"model-based", "model-based-episode"}
    # The episode-signal learner is the model-based one on episode totals, seed for seed.
    expected = hrc_asp.train("model-based", problem_path(out, 6), episodes=100, seed=0,
                             time_signal="episode")
    assert [row["sequence"] for row in logs["model-based-episode"]] == \
        [" ".join(map(str, r.sequence)) for r in expected.records]
    for name in ("model-based", "model-based-episode"):
        assert f"| {name} | 6 | 1 | 100 | optimum |" in report
    signal = get_learner("model-based").defaults["time_signal"]
    assert f"model-based ({signal} signal), model-based-episode (episode signal)" in report
    assert "![6 tasks, against the optimum" in report
    assert (out / "figures" / "curves-tasks-06.png").stat().st_size > 0


def test_the_episode_learner_refuses_another_time_signal():
    from hrc_asp.policies import get_learner

    learner = get_learner("model-based-episode")
    assert learner.merged_hyperparameters()["time_signal"] == "episode"
    with pytest.raises(ConfigurationError, match="time_signal is 'episode' by definition"):
        learner.merged_hyperparameters({"time_signal": "step"})


def test_the_products_suite_runs_its_learners_at_equal_budgets(monkeypatch, tmp_path):
    from hrc_asp.problem.suite import lookup

    tasks = [lookup(name).tasks for name in scaling.SUITES["products"]]
    assert tasks == sorted(tasks) and tasks[0] == 25 and tasks[-1] == 111
    assert scaling.SUITES["real"] == scaling.REAL_SUITE  # the small suite stays as it was
    seen = {}
    monkeypatch.setattr(scaling, "run_scaling",
                        lambda config, *a, **k: seen.update(config=config) or 1 / 0)
    with pytest.raises(ZeroDivisionError):
        main(["scale", "--suite", "products", "--out", str(tmp_path / "run")])
    config = seen["config"]
    assert config.sizes == () and config.entries == scaling.PRODUCTS_SUITE
    assert config.learners == ("a2c", "ppo", "model-based", "model-based-episode", "greedy")
    assert {config.episodes_of(name) for name in config.learners} == {1000}
    with pytest.raises(ZeroDivisionError):
        main(["scale", "--suite", "products", "--learners", "greedy", "--episodes", "300",
              "--out", str(tmp_path / "run")])
    assert (seen["config"].learners, seen["config"].episodes) == (("greedy",), 300)


def test_a_suite_reference_is_read_from_the_table_only_for_the_same_problem(
        tmp_path, monkeypatch, shared_data):
    import hashlib

    monkeypatch.setenv("HRC_ASP_DATA", str(shared_data))
    table = tmp_path / "table"
    config = ScalingConfig(learners=("greedy",), entries=("salbp/mertens",), seeds=(0,),
                           episodes=100, reference_table=str(table))
    out = tmp_path / "run"
    path = references.write_problem(config, out, "salbp/mertens")
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    record = {"entry": "salbp/mertens", "tasks": 7, "problem_sha256": digest,
              "settings": {"method": "auto", "work": 60.0}, "wall_time_s": 0.5,
              "result": {"time": 30.0, "lower_bound": 30.0, "optimal": True, "method": "dp",
                         "status": "optimal", "wall_time": 0.4}}
    (table / "salbp").mkdir(parents=True)
    (table / "salbp" / "mertens.json").write_text(json.dumps(record))

    def no_solver(*args, **kwargs):
        raise AssertionError("solved, though the table holds the reference")

    monkeypatch.setattr(references, "solve_reference", no_solver)
    reference, solved = references.compute_reference(config, out, "salbp/mertens")
    assert not solved and reference["time"] == 30.0 and reference["wall_time_s"] == 0.4
    saved = json.loads((size_folder(out, "salbp/mertens") / "reference.json").read_text())
    assert saved["table"] == str(table / "salbp" / "mertens.json")
    # Another problem file: the table's record does not hold; the solver runs.
    record["problem_sha256"] = "0" * 64
    (table / "salbp" / "mertens.json").write_text(json.dumps(record))
    (size_folder(out, "salbp/mertens") / "reference.json").unlink()
    with pytest.raises(AssertionError, match="solved, though"):
        references.compute_reference(config, out, "salbp/mertens")
