"""Training the robot and the pair, the HRC study, and the HRC commands (short runs)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import hrc_asp
from hrc_asp.cli import main
from hrc_asp.cli.play import play
from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.experiments.teams import HRCStudyConfig, run_hrc_study, write_hrc_report
from hrc_asp.mdp.team import HUMAN, ROBOT
from hrc_asp.policies.baselines import RandomPolicy
from hrc_asp.policies.team import GreedyRobotPolicy, load_team_policy, play_team_episode
from hrc_asp.policies.team.ppo import PairPPO, RobotPPO
from hrc_asp.policies.team.vec_env import pair_vec_env
from hrc_asp.seeding import trial_seeds


def test_supersuit_vector_env_hands_the_masks_to_the_learner(airplane):
    venv = pair_vec_env(PairPPO.make_env("airplane"), copies=2, env_seed=trial_seeds(3).env)
    observations = venv.reset()
    assert venv.num_envs == 4 and observations.shape == (4, venv.observation_space.shape[0])
    assert venv.has_attr("action_masks")
    for _ in range(30):
        masks = np.stack(venv.env_method("action_masks"))
        assert masks.shape == (4, airplane.n_tasks + 1) and masks.any(axis=1).all()
        # Slot order is (robot, human) per copy; the identity digit says which.
        identity = 2 * airplane.n_tasks + 2 * (airplane.n_tools + 1) + 1
        assert observations[:, identity].tolist() == [0.0, 1.0, 0.0, 1.0]
        actions = np.array([np.random.default_rng(0).choice(np.flatnonzero(m)) for m in masks])
        observations, _, _, _ = venv.step(actions)  # invalid_action="raise": masks are right


def _mean_makespan(robot, episodes=8):
    env = hrc_assembly_v0.parallel_env(invalid_action="raise")
    return np.mean([play_team_episode(env, robot, None, seed)["makespan"]
                    for seed in range(episodes)])


def test_trained_robot_beats_random_and_greedy_robots(airplane):
    trained = _mean_makespan(RobotPPO("airplane", seed=0).learn(steps=4_000).policy)
    random_robot = _mean_makespan(RandomPolicy(0))
    greedy = _mean_makespan(GreedyRobotPolicy(airplane))
    assert trained < random_robot - 3.0
    assert trained < greedy


def test_joint_training_learns_a_team_that_finishes_without_invalid_actions():
    before = PairPPO("airplane", seed=1).learn(steps=500).policy  # one rollout
    after = PairPPO("airplane", seed=1).learn(steps=8_000).policy
    # "penalize": an invalid action is counted (and taken as a wait), not raised
    env = hrc_assembly_v0.parallel_env(invalid_action="penalize")
    makespans = {}
    for name, policy in (("before", before), ("after", after)):
        summary = play_team_episode(env, policy, policy, seed=0)
        assert summary["finished"] and sum(summary["invalid_actions"].values()) == 0
        makespans[name] = summary["makespan"]
    random_pair = np.mean([play_team_episode(env, RandomPolicy(s), RandomPolicy(s + 9),
                                             seed=s)["makespan"] for s in range(8)])
    assert makespans["after"] < makespans["before"], makespans  # training improved the team
    assert makespans["after"] < random_pair


def test_hrc_study_resumes_and_reports(tmp_path):
    config = HRCStudyConfig(seeds=(0, 1), robot_steps=512, joint_steps=512, episodes=2)
    out = tmp_path / "hrc"
    first = run_hrc_study(HRCStudyConfig(seeds=(0,), robot_steps=512, joint_steps=512,
                                         episodes=2), out, jobs=1)
    assert first["ran"] == 1
    log0 = (out / "trials" / "seed00.csv").read_bytes()
    assert run_hrc_study(config, out, jobs=1)["ran"] == 1  # seed 0 was kept
    assert (out / "trials" / "seed00.csv").read_bytes() == log0
    report = write_hrc_report(out).read_text()
    for method in ("human alone", "random robot", "greedy robot", "trained robot",
                   "trained pair"):
        assert f"| {method} |" in report
    assert (out / "figures" / "gantt_trained_pair.png").stat().st_size > 1000
    again = tmp_path / "again"
    run_hrc_study(config, again, jobs=1)
    assert (again / "trials" / "seed01.csv").read_bytes() == \
        (out / "trials" / "seed01.csv").read_bytes(), "the same seed gives the same trial"


def test_cli_train_hrc_and_play_with_the_saved_robot(tmp_path, monkeypatch, capsys):
    folder = tmp_path / "robot"
    assert main(["train-hrc", "robot", "--steps", "300", "--out", str(folder)]) == 0
    facts = load_team_policy(folder).trained_on
    assert facts["mode"] == "robot" and facts["problem"] == "airplane"
    # The run's episode log beside it: the records hrc_asp.train gives for the same seed.
    with open(folder / "episodes.csv", newline="") as handle:
        logged = list(csv.DictReader(handle))
    records = hrc_asp.train("robot-ppo", "airplane", steps=300, seed=0).records
    assert logged and logged == [{k: str(v) for k, v in r.as_row().items()} for r in records]
    # The person types an impossible task, then always the first task offered.
    typed = iter(["42"] + ["first"] * 50)

    def read(prompt: str) -> str:
        text = next(typed)
        if text == "first":
            return prompt.split(": ", 1)[1].split(" ", 1)[0]
        return text

    monkeypatch.setattr("builtins.input", read)
    assert main(["play", "--robot", str(folder), "--record", str(tmp_path / "play.jsonl")]) == 0
    out = capsys.readouterr().out
    assert "there is no task 42" in out and "finished in" in out and "human |" in out


def test_play_quits_cleanly_and_runs_with_greedy_robot(airplane):
    env = hrc_assembly_v0.parallel_env(render_mode="ansi", invalid_action="raise")
    lines: list[str] = []
    assert play(env, GreedyRobotPolicy(airplane), read=lambda _: "q",
                write=lines.append) is None
    assert lines[-1].startswith("stopped")
    answers = iter(["w", "8", "7", "1", "2", "3", "4", "5", "6"] * 3)

    def read(prompt):
        return next(answers)

    summary = play(env, GreedyRobotPolicy(airplane), read=read, write=lines.append)
    assert summary is not None and summary["finished"]
    assert "you cannot wait now" in "\n".join(lines)
    assert {ROBOT, HUMAN} == set(summary["schedule"])


@pytest.mark.parametrize(("argv", "message"), [
    (["play", "--human-model", "nobody"], "unknown human model 'nobody'"),
    (["play", "--human-option", "fatigue_limt=0.3", "--human-model", "fatigued"],
     "unknown option 'fatigue_limt'"),
    (["play", "--robot", "/no/such/policy"], "not a saved HRC policy"),
    (["hrc-study", "--human-model", "x:y"], "cannot import 'x'"),
    (["play", "--human-model", "hrc_asp.humans:HumanModel"], "cannot be built"),
    (["hrc-study", "--human-option", "fatigue_rate=inf", "--human-model", "fatigued"],
     "must be a finite number"),
])
def test_hrc_commands_reject_bad_input(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_a_human_option_without_a_value_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as caught:  # argparse's own error
        main(["train-hrc", "robot", "--out", "x", "--human-option", "noequals"])
    assert caught.value.code == 2
    assert "argument --human-option: expected KEY=VALUE, got 'noequals'" in \
        capsys.readouterr().err


def test_broken_saved_policies_are_clear_errors(tmp_path, capsys):
    folder = tmp_path / "p"
    folder.mkdir()
    (folder / "policy.json").write_text("[1, 2]")
    assert main(["play", "--robot", str(folder)]) == 2
    assert "expected a JSON object" in capsys.readouterr().err
    (folder / "policy.json").write_text('{"algorithm": "random"}')
    assert main(["play", "--robot", str(folder)]) == 2
    assert "not a MaskablePPO policy" in capsys.readouterr().err


def test_saved_policy_facts_are_json(tmp_path):
    policy = RobotPPO("airplane", seed=0).learn(steps=200).policy
    folder = policy.save(tmp_path / "p", trained_on={"mode": "robot"})
    facts = json.loads((folder / "policy.json").read_text())["trained_on"]
    assert facts == {"mode": "robot"}
    folder = policy.save(tmp_path / "q")  # what the learner recorded
    facts = json.loads((folder / "policy.json").read_text())["trained_on"]
    assert facts["observation_shape"] == [policy.network.observation_space.shape[0]]
    assert facts["mode"] == "robot" and facts["timesteps"] == 200 and facts["seed"] == 0
