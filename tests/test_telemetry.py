"""TensorBoard telemetry: event files per run, the scalars each learner records, no effect on
the numbers, and a clear refusal without TensorBoard."""

from __future__ import annotations

import functools
from dataclasses import replace

import pytest
from stable_baselines3.common.logger import configure
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from hrc_asp.cli import main
from hrc_asp.envs import AssemblySequenceEnv
from hrc_asp.experiments.paper import StudyConfig, Trial, run_study
from hrc_asp.policies import get_learner
from hrc_asp.policies import telemetry as telemetry_module
from hrc_asp.policies.base import logged_env
from hrc_asp.policies.rainbow import Rainbow, build_rainbow
from hrc_asp.policies.telemetry import EVENT_FILES, Telemetry, run_folder

EPISODE_TAGS = {"episode/reward", "episode/deterministic_time", "episode/assembly_time",
                "episode/unwanted", "episode/finished", "episode/invalid_actions",
                "episode/steps"}


def scalars(folder) -> dict[str, list[tuple[int, float]]]:
    """Every scalar tag in a run folder's event files: (step, value) pairs."""
    assert list(folder.glob(EVENT_FILES)), f"no event file in {folder}"
    events = EventAccumulator(str(folder))
    events.Reload()
    return {tag: [(s.step, s.value) for s in events.Scalars(tag)]
            for tag in events.Tags()["scalars"]}


def env_factory(invalid_action: str = "raise"):
    return functools.partial(AssemblySequenceEnv, "airplane", invalid_action=invalid_action)


def train(name, episodes, hp, seed=0, telemetry=None):
    return get_learner(name)("airplane", seed, **(hp or {})).learn(episodes, telemetry=telemetry)


def train_with_telemetry(name, folder, episodes, hp, seed=0):
    telemetry = Telemetry(folder)
    try:
        result = train(name, episodes, hp, seed, telemetry)
    finally:
        telemetry.close()
    return result, scalars(folder)


def check_episode_tags(tags, records):
    assert set(tags) >= EPISODE_TAGS
    assert len(tags["episode/reward"]) == len(records)
    assert [v for _, v in tags["episode/reward"]] == pytest.approx([r.reward for r in records])
    assert [v for _, v in tags["episode/deterministic_time"]] == pytest.approx(
        [r.deterministic_time for r in records])
    steps = [s for s, _ in tags["episode/reward"]]
    assert steps == sorted(steps) and steps[-1] == sum(r.steps for r in records)


def test_qlearning_records_epsilon_loss_and_episodes(tmp_path):
    result, tags = train_with_telemetry("qlearning", tmp_path, 30, None)
    check_episode_tags(tags, result.records)
    assert {"rollout/exploration_rate", "train/loss", "train/states"} <= set(tags)
    epsilons = [v for _, v in tags["rollout/exploration_rate"]]
    assert epsilons[0] == pytest.approx(1.0) and epsilons[-1] < epsilons[0]


def test_dqn_records_sb3s_scalars(tmp_path):
    result, tags = train_with_telemetry("dqn", tmp_path, 20, {"learning_starts": 40})
    check_episode_tags(tags, result.records)
    assert {"train/loss", "train/learning_rate", "rollout/exploration_rate"} <= set(tags)


def test_ppo_records_losses_and_entropy(tmp_path):
    result, tags = train_with_telemetry("ppo", tmp_path, 20, {"n_steps": 32,
                                                             "batch_size": 32})
    check_episode_tags(tags, result.records)
    assert {"train/entropy_loss", "train/value_loss", "train/policy_gradient_loss",
            "train/approx_kl", "train/loss"} <= set(tags)


def test_rainbow_records_what_sb3s_dqn_records(tmp_path):
    hp = {"learning_starts": 40, "noisy": False}
    result, tags = train_with_telemetry("rainbow", tmp_path, 20, hp)
    check_episode_tags(tags, result.records)
    assert {"train/loss", "train/learning_rate", "rollout/exploration_rate",
            "train/prioritized_beta"} <= set(tags)
    # epsilon-greedy without noisy nets: the rate decays from epsilon_start
    assert tags["rollout/exploration_rate"][-1][1] < 1.0


def test_rainbow_agent_records_into_any_sb3_logger(tmp_path):
    """The agent's own logger.record calls, as SB3's DQN makes them (n_updates: not to
    TensorBoard, but to the other outputs)."""
    env = logged_env(env_factory("penalize"), 1000)
    model = build_rainbow(env, {**Rainbow.defaults, "learning_starts": 20}, 0)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(200, log_interval=1)
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    assert {"train/loss", "train/n_updates", "train/learning_rate",
            "rollout/exploration_rate"} <= set(header)


def test_rainbow_without_an_output_records_nothing_per_step():
    env = logged_env(env_factory("penalize"), 1000)
    model = build_rainbow(env, {**Rainbow.defaults, "learning_starts": 20}, 0)
    model.learn(100, log_interval=None)
    assert not model._recording
    assert not {"train/loss", "rollout/exploration_rate"} & set(model.logger.name_to_value)


def test_model_based_records_its_belief(tmp_path):
    result, tags = train_with_telemetry("model-based", tmp_path, 10, None)
    check_episode_tags(tags, result.records)
    assert {"train/planned", "train/live_rules", "train/time_error"} <= set(tags)


@pytest.mark.parametrize("name, hp", [
    ("qlearning", None),
    ("dqn", {"learning_starts": 40}),
    ("rainbow", {"learning_starts": 40}),
    ("rainbow-masked", {"learning_starts": 40}),
    ("ppo", None),
    ("a2c", None),
    ("model-based", None),
])
def test_telemetry_changes_no_number(tmp_path, name, hp):
    plain = train(name, 15, hp, seed=3)
    logged, _ = train_with_telemetry(name, tmp_path, 15, hp, seed=3)
    assert logged.records == plain.records


def test_a_failed_run_keeps_the_earlier_runs_events(tmp_path):
    folder = tmp_path / "run"
    with Telemetry(folder) as first:
        first.record("episode/reward", 1.0)
        first.dump(1)
    (earlier,) = folder.glob(EVENT_FILES)
    with pytest.raises(RuntimeError), Telemetry(folder) as second:
        second.record("episode/reward", 2.0)
        raise RuntimeError("interrupted")
    assert earlier.exists() and len(list(folder.glob(EVENT_FILES))) == 2
    with Telemetry(folder) as third:
        third.record("episode/reward", 3.0)
        third.dump(1)
    assert not earlier.exists() and len(list(folder.glob(EVENT_FILES))) == 1
    assert scalars(folder)["episode/reward"] == [(1, 3.0)]


def test_cli_train_writes_one_stable_folder_per_run(tmp_path):
    board = tmp_path / "tb"
    argv = ["train", "qlearning", "--episodes", "20", "--seed", "3", "--stochastic",
            "--out", str(tmp_path / "policy"), "--tensorboard", str(board)]
    assert main(argv) == 0
    folder = board / "qlearning" / "stochastic" / "seed3"
    assert set(scalars(folder)) >= EPISODE_TAGS
    assert main(argv) == 0  # the same run again replaces its events
    assert len(list(folder.glob(EVENT_FILES))) == 1
    assert len(scalars(folder)["episode/reward"]) == 20


def test_cli_train_hrc_records_ppo_and_team_metrics(tmp_path):
    board = tmp_path / "tb"
    assert main(["train-hrc", "robot", "--steps", "128", "--set", "n_steps=64",
                 "--out", str(tmp_path / "robot"), "--tensorboard", str(board)]) == 0
    tags = scalars(board / "ppo-robot" / "airplane" / "seed0")
    assert {"episode/reward", "episode/makespan", "episode/unwanted",
            "train/entropy_loss", "train/value_loss"} <= set(tags)


def test_study_workers_write_their_own_folders_and_the_same_logs(tmp_path):
    config = StudyConfig(algorithms=("qlearning",), seeds=(0, 1), episodes=100)
    run_study(config, tmp_path / "plain", jobs=1)
    run_study(config, tmp_path / "logged", jobs=2, tensorboard=tmp_path / "tb")
    plain = {p.name: p.read_bytes() for p in (tmp_path / "plain" / "trials").glob("*.csv")}
    logged = {p.name: p.read_bytes() for p in (tmp_path / "logged" / "trials").glob("*.csv")}
    assert plain == logged and len(plain) == 4
    for setting in ("deterministic", "stochastic"):
        for seed in (0, 1):
            tags = scalars(tmp_path / "tb" / "qlearning" / setting / f"seed{seed}")
            assert len(tags["episode/reward"]) == 100


def test_the_tensorboard_folder_is_no_part_of_the_trial():
    trial = StudyConfig(algorithms=("qlearning",), seeds=(0,), episodes=100).trials()[0]
    logged = replace(trial, tensorboard="/somewhere")
    assert logged.signature() == trial.signature() and logged.identity() == trial.identity()
    assert logged.telemetry_folder() == run_folder("/somewhere", "qlearning", trial.setting, 0)
    assert Trial("dqn", "stochastic", 2, 100, "airplane", observe_history=True,
                 tensorboard="/tb").telemetry_folder() == run_folder(
        "/tb", "dqn-history", "stochastic", 2)


@pytest.mark.parametrize("argv", [
    ["train", "qlearning", "--episodes", "5"],
    ["reproduce", "--algorithms", "qlearning", "--seeds", "1", "--episodes", "100"],
    ["train-hrc", "robot", "--steps", "64"],
])
def test_tensorboard_missing_is_one_line_before_training(tmp_path, capsys, monkeypatch, argv):
    monkeypatch.setattr(telemetry_module, "tensorboard_available", lambda: False)
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out), "--tensorboard", str(tmp_path / "tb")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install hrc-asp[tensorboard]" in err
    assert not out.exists() and not (tmp_path / "tb").exists()


def test_tensorboard_is_refused_with_a_ray_cluster(tmp_path, capsys):
    argv = ["reproduce", "--algorithms", "qlearning", "--seeds", "1", "--episodes", "100",
            "--out", str(tmp_path / "run"), "--backend", "ray", "--address", "ray://nowhere:1",
            "--tensorboard", str(tmp_path / "tb")]
    assert main(argv) == 2
    assert "not with --address" in capsys.readouterr().err
    assert not (tmp_path / "tb").exists()

