"""Cross-play: robots trained beside one human evaluated beside every other (short runs)."""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil
from pathlib import Path

import pytest

from hrc_asp.cli import main
from hrc_asp.cli.common import _seeds
from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.envs.hrc_assembly_v0 import parallel_env
from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments import runner
from hrc_asp.experiments.cross_play import (
    GREEDY,
    MATRIX_COLUMNS,
    POPULATION,
    CrossPlayConfig,
    HumanSpec,
    default_heldout_humans,
    read_config,
    run_cross_play,
    write_cross_play_report,
)
from hrc_asp.humans import human_model_names
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.policies.team import GreedyRobotPolicy, load_team_policy, play_team_episode

TRAIN = ("fatigued", "boltzmann-fatigued")
HELDOUT = ("fatigued-slow",)
TINY = CrossPlayConfig(train_humans=TRAIN, heldout_humans=HELDOUT, seeds=(0,), robot_steps=64,
                       episodes=2)


def matrix(out: Path) -> list[dict[str, str]]:
    with (out / "matrix.csv").open(newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cross") / "study"
    assert run_cross_play(TINY, out, jobs=1)["ran"] == 3  # the greedy robot and two trained
    write_cross_play_report(out)
    return out


# ----------------------------------------------------------------------------- specs


@pytest.mark.parametrize(("text", "model", "options"), [
    ("fatigued", "fatigued", {}),
    (" boltzmann-fatigued:beta=0.3 ", "boltzmann-fatigued", {"beta": 0.3}),
    ("fatigued:fatigue_limit=1,slowdown=true", "fatigued", {"fatigue_limit": 1,
                                                              "slowdown": True}),
    ("randomized:inner=fatigued,fatigue_rate=uniform(0.01, 0.04)", "randomized",
     {"inner": "fatigued", "fatigue_rate": "uniform(0.01, 0.04)"}),
    ("my.models:Tired", "my.models:Tired", {}),
    ("my.models:Tired:rate=2", "my.models:Tired", {"rate": 2}),
])
def test_a_spec_is_a_model_and_its_options(text, model, options):
    spec = HumanSpec.parse(text)
    assert (spec.model, spec.kwargs) == (model, options)
    assert HumanSpec.parse(spec.label) == spec  # the label reads back as the same spec
    assert HumanSpec.of(model, **options) == spec  # option order does not matter


@pytest.mark.parametrize("text", ["", ":beta=1", "fatigued:beta=1,oops", "fatigued:a=1,a=2",
                                  "fatigued:1a=2", "fatigued:=3"])
def test_a_malformed_spec_is_refused_naming_it(text):
    with pytest.raises(ConfigurationError, match="human spec"):
        HumanSpec.parse(text)


def test_the_defaults_cover_the_presets_a_population_and_held_out_models():
    labels = [s.label for s in CrossPlayConfig().train_humans]
    assert labels == ["fatigued", "fatigued-fast", "fatigued-slow-recovery",
                      "boltzmann-fatigued", POPULATION.label]
    assert POPULATION.kwargs == {"inner": "fatigued", "fatigue_rate": "uniform(0.01, 0.04)",
                                 "recovery_rate": "uniform(0.025, 0.10)"}
    heldout = default_heldout_humans()
    assert HumanSpec.of("boltzmann-fatigued", beta=0.3) in heldout
    assert HumanSpec("fatigued-slow") in heldout and HumanSpec("fatigued-fast-recovery") in heldout
    assert (HumanSpec("adaptive") in heldout) == ("adaptive" in human_model_names())
    assert not {s.label for s in heldout} & set(labels)


@pytest.mark.parametrize(("changes", "message"), [
    ({"train_humans": ()}, "at least one training human"),
    ({"heldout_humans": ("fatigued",)}, "named twice"),
    ({"train_humans": ("fatigued", "fatigued")}, "named twice"),
    ({"train_humans": ("no-such-human",)}, "human spec 'no-such-human': unknown human model"),
    ({"heldout_humans": ("fatigued:speed=2",)}, "human spec 'fatigued:speed=2': .*unknown "
                                                 "option 'speed'"),
    ({"rules": "redecide"}, "rules must be a TeamRules"),
    ({"seeds": ()}, "seed"),
    ({"robot_steps": 0}, "robot_steps"),
])
def test_a_bad_configuration_is_refused(changes, message):
    fields = {"train_humans": TRAIN, "heldout_humans": HELDOUT, **changes}
    with pytest.raises(ConfigurationError, match=message):
        CrossPlayConfig(**fields)


# ----------------------------------------------------------------------------- the study


def test_every_robot_is_evaluated_beside_every_human(study):
    table = matrix(study)
    assert tuple(table[0]) == MATRIX_COLUMNS
    humans = [*TRAIN, *HELDOUT]
    assert [(r["trained_with"], r["evaluated_with"]) for r in table] == \
        [(robot, human) for robot in (GREEDY, *TRAIN) for human in humans]
    assert all(r["heldout"] == str(r["evaluated_with"] in HELDOUT) for r in table)
    assert all(r["seeds"] == "1" and r["invalid_actions"] == "0" for r in table)
    assert all(float(r["makespan"]) > 0 and 0 <= float(r["unwanted"]) <= 1 for r in table)
    assert read_config(study) == TINY


def test_the_cells_are_the_episodes_of_those_robots_beside_those_humans(study):
    """Replaying the saved robot and the greedy one gives the matrix's makespans."""
    cells = {(r["trained_with"], r["evaluated_with"]): float(r["makespan"])
             for r in matrix(study)}
    trial = TINY.trials()[2]
    assert trial.robot == "boltzmann-fatigued"
    policy = load_team_policy(study / "policies" / f"robot-{trial.name}")
    facts = policy.trained_on
    assert facts["human_model"] == "boltzmann-fatigued" and facts["timesteps"] == 64
    for human in ("fatigued", "fatigued-slow"):
        env = hrc_assembly_v0.parallel_env(human_model=human, invalid_action="raise")
        for robot, policy_of in ((GREEDY, GreedyRobotPolicy(env.problem)),
                                 ("boltzmann-fatigued", policy)):
            makespans = [play_team_episode(env, policy_of, None, episode)["makespan"]
                         for episode in range(2)]
            assert cells[(robot, human)] == pytest.approx(sum(makespans) / 2, abs=1e-9)


def test_the_report_has_the_three_matrices_and_the_command(study):
    report = (study / "report.md").read_text()
    for title in ("## Makespan [t.u.]", "## Unwanted rate", "## Peak fatigue",
                  "## Own partner vs other partners"):
        assert title in report
    assert report.count("| robot trained beside | H1 | H2 | H3 † |") == 3
    assert report.count("| greedy robot (untrained) |") == 3
    assert "| H3 | `fatigued-slow` | held out |" in report
    # "--seeds 0-0": a lone number would be a count of seeds
    assert ("hrc-asp cross-play --problem airplane --seeds 0-0 --robot-steps 64 "
            "--episodes 2 --train-human fatigued --train-human boltzmann-fatigued "
            "--heldout-human fatigued-slow") in report


@pytest.mark.parametrize("seeds", [(3,), (0, 1, 2), (1, 4, 5)])
def test_the_printed_command_runs_the_same_seeds(seeds):
    words = dataclasses.replace(TINY, seeds=seeds).command().split()
    assert _seeds(words[words.index("--seeds") + 1]) == seeds


def test_a_rerun_resumes_and_a_changed_budget_reruns_only_the_trained_robots(study, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(study, out)
    logs = {p.name: p.read_bytes() for p in (out / "trials").glob("*.csv")}
    assert run_cross_play(TINY, out, jobs=1)["ran"] == 0
    more = CrossPlayConfig(train_humans=TRAIN, heldout_humans=HELDOUT, seeds=(0,),
                           robot_steps=65, episodes=2)
    assert run_cross_play(more, out, jobs=1)["ran"] == 2  # the greedy robot's trial is kept
    assert (out / "trials" / "seed00-greedy.csv").read_bytes() == logs["seed00-greedy.csv"]
    assert all(runner.is_complete(out, trial) for trial in more.trials())
    assert json.loads((out / "cross_play.json").read_text())["config"]["robot_steps"] == 65


def test_the_same_configuration_gives_the_same_matrix(study, tmp_path):
    out = tmp_path / "again"
    run_cross_play(TINY, out, jobs=1)
    write_cross_play_report(out)
    assert (out / "matrix.csv").read_bytes() == (study / "matrix.csv").read_bytes()
    for log in (study / "trials").glob("*.csv"):
        assert (out / "trials" / log.name).read_bytes() == log.read_bytes()


# ----------------------------------------------------------------------------- the command


def test_the_command_runs_a_cross_play_study(tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["cross-play", "--seeds", "1", "--robot-steps", "64",
                 "--episodes", "1", "--train-human", "fatigued-fast",
                 "--heldout-human", "boltzmann-fatigued:beta=0.3", "--out", str(out),
                 "--jobs", "1"]) == 0
    assert "report:" in capsys.readouterr().out
    config = read_config(out)
    assert [s.label for s in config.train_humans] == ["fatigued-fast"]
    assert config.heldout_humans == (HumanSpec.of("boltzmann-fatigued", beta=0.3),)
    assert [(r["trained_with"], r["heldout"]) for r in matrix(out)] == [
        (GREEDY, "False"), (GREEDY, "True"), ("fatigued-fast", "False"),
        ("fatigued-fast", "True")]


@pytest.mark.parametrize(("argv", "message"), [
    (["--train-human", "fatigued:speed=2"],
     "human spec 'fatigued:speed=2': human model 'fatigued': unknown option 'speed'"),
    (["--heldout-human", "nobody"], "human spec 'nobody': unknown human model"),
])
def test_the_command_refuses_bad_input_in_one_line(argv, message, tmp_path, capsys):
    assert main(["cross-play", *argv, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hrc-asp: error: ") and message in err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("argv", [
    ["cross-play", "--joint-steps", "10"],  # it trains robots only, no pair
    ["cross-play", "--human-model", "fatigued"],  # the humans are --train/--heldout-human
    ["cross-play", "--human-option", "beta=1"],
    ["cross-play", "--cross-play"],
    ["hrc-study", "--cross-play"],
    ["hrc-study", "--train-human", "fatigued"],
    ["hrc-study", "--heldout-human", "fatigued"],
])
def test_each_command_refuses_the_others_options(argv, tmp_path, capsys):
    with pytest.raises(SystemExit) as caught:
        main([*argv, "--out", str(tmp_path / "x")])
    assert caught.value.code == 2
    last = capsys.readouterr().err.splitlines()[-1]
    assert last.startswith(f"hrc-asp: error: unrecognized arguments: {argv[1]}")
    assert not (tmp_path / "x").exists()


def test_a_malformed_spec_on_the_command_line_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as caught:
        main(["cross-play", "--train-human", "fatigued:beta=1,oops"])
    assert caught.value.code == 2
    assert "human spec 'fatigued:beta=1,oops'" in capsys.readouterr().err.splitlines()[-1]


def test_the_hrc_study_keeps_its_defaults(monkeypatch, tmp_path):
    seen = {}

    def fake_run(config, out, **kwargs):
        seen.update(config=config, out=out)
        raise ConfigurationError("stop")

    monkeypatch.setattr("hrc_asp.cli.hrc_commands.run_hrc_study", fake_run)
    monkeypatch.chdir(tmp_path)
    assert main(["hrc-study"]) == 2
    assert seen["config"].joint_steps == 100_000 and seen["out"] == Path("runs") / "hrc-study"


def test_the_command_passes_the_team_rules_and_writes_them_into_the_report_command(
        monkeypatch, tmp_path):
    seen = {}

    def fake_run(config, out, **kwargs):
        seen.update(config=config, out=out)
        raise ConfigurationError("stop")

    monkeypatch.setattr("hrc_asp.cli.hrc_commands.run_cross_play", fake_run)
    monkeypatch.chdir(tmp_path)
    assert main(["cross-play", "--conflict-rule", "wait",
                 "--fatigue-constraint", "--stochastic", "--train-human", "fatigued",
                 "--heldout-human", "fatigued-slow"]) == 2
    config = seen["config"]
    assert config.rules == TeamRules(conflict_rule="wait", fatigue_constraint=True,
                                     stochastic=True)
    assert seen["out"] == Path("runs") / "cross-play"
    assert config.command().endswith("--heldout-human fatigued-slow --stochastic "
                                     "--conflict-rule wait --fatigue-constraint")


def test_the_constraints_rests_are_counted(tmp_path: Path) -> None:
    """Under the fatigue constraint with a limit of 0.2 the greedy robot's team stops once for
    the human's rest (replayed below): the matrix counts the team's rests, which are not in
    the infos."""
    tight = "fatigued:fatigue_limit=0.2"
    config = CrossPlayConfig(train_humans=(tight,), heldout_humans=(), seeds=(0,),
                             robot_steps=64, episodes=1,
                             rules=TeamRules(fatigue_constraint=True))
    run_cross_play(config, tmp_path, jobs=1)
    write_cross_play_report(tmp_path)
    env = parallel_env(problem="airplane", human_model="fatigued",
                       human_options={"fatigue_limit": 0.2}, invalid_action="raise",
                       rules=TeamRules(fatigue_constraint=True))
    play_team_episode(env, GreedyRobotPolicy(env.problem), None, 0)
    assert env.team.rests == 1
    (greedy,) = [row for row in matrix(tmp_path) if row["trained_with"] == "greedy robot"]
    assert float(greedy["rests"]) == 1.0
