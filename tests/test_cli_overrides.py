"""``--set KEY=VALUE`` and ``--hyperparameters FILE`` on train, reproduce and train-hrc: they
reach the trainer, are checked before training, and are part of each trial's signature."""

from __future__ import annotations

import argparse
import json

import pytest

from hrc_asp.cli import main
from hrc_asp.cli.common import _hyperparameter
from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.paper import StudyConfig, run_study
from hrc_asp.experiments.runner import trial_paths


def policy_meta(folder):
    return json.loads((folder / "policy.json").read_text())


def train_qlearning(tmp_path, *extra: str) -> dict:
    out = tmp_path / "policy"
    assert main(["train", "qlearning", "--episodes", "5", "--out", str(out), *extra]) == 0
    return policy_meta(out)


@pytest.mark.parametrize("text, expected", [
    ("learning_rate=3e-4", ("learning_rate", 3e-4)),
    ("net_arch=[128,128]", ("net_arch", [128, 128])),
    ("noise_resample=episode", ("noise_resample", "episode")),
    ("noisy=false", ("noisy", False)),
    ("ent_coef_final = 0.001", ("ent_coef_final", 0.001)),
])
def test_set_reads_toml_values(text, expected):
    assert _hyperparameter(text) == expected


@pytest.mark.parametrize("text", ["learning_rate", "=3", "dqn.learning_rate=1", "lr=",
                                  "net_arch=[64, 64", "n=2,000"])
def test_set_refuses_malformed_arguments(text):
    with pytest.raises(argparse.ArgumentTypeError):
        _hyperparameter(text)


def test_set_reaches_the_trainer_and_the_saved_record(tmp_path):
    meta = train_qlearning(tmp_path, "--set", "initial_q=2.5")
    assert meta["initial_q"] == 2.5  # the Q-table the trainer built
    facts = meta["trained_on"]
    assert facts["overrides"] == {"initial_q": 2.5}
    assert facts["hyperparameters"]["initial_q"] == 2.5
    assert facts["hyperparameters"]["learning_rate"] == 0.3  # the study's, kept


def test_file_then_set_on_top(tmp_path):
    file = tmp_path / "hp.toml"
    file.write_text("# mine\n[params]\ninitial_q = 1.5\nepsilon_end = 0.2\n")
    assert train_qlearning(tmp_path, "--hyperparameters", str(file))["initial_q"] == 1.5
    meta = train_qlearning(tmp_path, "--hyperparameters", str(file), "--set", "initial_q=3")
    assert meta["initial_q"] == 3.0
    assert meta["trained_on"]["overrides"] == {"initial_q": 3, "epsilon_end": 0.2}


@pytest.mark.parametrize("argv, named", [
    (["--set", "learning_rat=0.1"], "'learning_rat'"),
    (["--set", "learning_rate=[1]"], "'learning_rate'"),
    (["--set", "initial_q=true"], "'initial_q'"),
    (["--set", "initial_q=1", "--set", "initial_q=2"], "initial_q is given twice"),
])
def test_bad_key_or_type_is_one_line_before_training(tmp_path, capsys, argv, named):
    out = tmp_path / "policy"
    assert main(["train", "qlearning", "--episodes", "5", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and named in err
    assert not out.exists()


@pytest.mark.parametrize("content, problem", [
    (None, "cannot read"),
    ("[params\nx = 1\n", "not a TOML file"),
    ("learning_rate = 0.1\n", "no [params] table"),
    ("[params]\ngama = 0.9\n", "'gama'"),
    ("[params]\ngamma = \"high\"\n", "'gamma'"),
])
def test_bad_file_is_named(tmp_path, capsys, content, problem):
    file = tmp_path / "hp.toml"
    if content is not None:
        file.write_text(content)
    out = tmp_path / "policy"
    assert main(["train", "qlearning", "--episodes", "5", "--out", str(out),
                 "--hyperparameters", str(file)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(file) in err and problem in err
    assert not out.exists()


def test_set_in_argparse_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["train", "qlearning", "--out", "x", "--set", "dqn.learning_rate=1"])
    assert stop.value.code == 2
    assert "KEY=VALUE" in capsys.readouterr().err


def test_reproduce_checks_every_algorithm(tmp_path, capsys):
    base = ["reproduce", "--seeds", "1", "--episodes", "100", "--out", str(tmp_path / "run")]
    assert main([*base, "--algorithms", "qlearning,dqn", "--set", "net_arch=[8]"]) == 2
    assert "'net_arch'" in capsys.readouterr().err  # qlearning has no network
    assert main([*base, "--algorithms", "random", "--set", "gamma=0.9"]) == 2
    assert "random takes no hyperparameters" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_overrides_are_part_of_the_signature():
    def signature(**given):
        config = StudyConfig(algorithms=("qlearning",), seeds=(0,), episodes=100,
                             hyperparameters=given)
        return config.trials()[0].signature()

    plain = signature()
    assert signature(learning_rate=0.2) != plain
    assert signature(learning_rate=0.2) == signature(learning_rate=0.2)
    assert signature(learning_rate=0.3) == plain  # the study's own value: the same numbers
    with pytest.raises(ConfigurationError, match="'learnin_rate'"):
        signature(learnin_rate=0.2)


def test_a_resumed_study_with_other_overrides_is_recomputed(tmp_path):
    def run(**given):
        config = StudyConfig(algorithms=("qlearning",), settings=("deterministic",),
                             seeds=(0,), episodes=100, hyperparameters=given)
        return config, run_study(config, tmp_path)

    assert run()[1]["ran"] == 1
    config, facts = run(initial_q=0.5)
    assert facts["ran"] == 1  # the stale trial is trained again
    _, record = trial_paths(tmp_path, config.trials()[0])
    recorded = json.loads(record.read_text())
    assert recorded["trial"]["hyperparameters"]["initial_q"] == 0.5
    assert recorded["hyperparameters"]["initial_q"] == 0.5  # what the trainer ran with
    assert json.loads((tmp_path / "study.json").read_text())["config"]["hyperparameters"] == {
        "initial_q": 0.5}
    assert run(initial_q=0.5)[1]["ran"] == 0


def test_train_hrc_takes_overrides(tmp_path, capsys):
    file = tmp_path / "ppo.toml"
    file.write_text("[params]\nn_steps = 32\nbatch_size = 32\n")
    out = tmp_path / "robot"
    assert main(["train-hrc", "robot", "--steps", "64", "--hyperparameters", str(file),
                 "--set", "n_epochs=2", "--out", str(out)]) == 0
    hp = policy_meta(out)["trained_on"]["hyperparameters"]
    assert (hp["n_steps"], hp["batch_size"], hp["n_epochs"]) == (32, 32, 2)
    assert main(["train-hrc", "robot", "--steps", "64", "--set", "n_step=32",
                 "--out", str(tmp_path / "other")]) == 2
    assert "'n_step'" in capsys.readouterr().err
