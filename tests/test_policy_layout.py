"""One saved-policy layout for single-agent and human-robot policies, one reader for both, and
a clear refusal of a folder that is not the policy its reader needs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

import hrc_asp
from hrc_asp.cli import main
from hrc_asp.envs import AssemblySequenceEnv, hrc_assembly_v0
from hrc_asp.errors import PolicyFileError
from hrc_asp.policies import load_policy
from hrc_asp.policies.saved import POLICY_FILE, TRAINED_ON, WEIGHTS_FILE
from hrc_asp.policies.sb3_policy import SB3Policy
from hrc_asp.policies.team import load_team_policy, play_team_episode, robot_policy
from hrc_asp.policies.team.ppo import RobotPPO

AIRPLANE = hrc_asp.load_problem("airplane")


@pytest.fixture(scope="module")
def fresh(tmp_path_factory) -> tuple[Path, Path]:
    """A freshly saved single-agent (A2C) policy and HRC robot policy (tiny budgets)."""
    tmp = tmp_path_factory.mktemp("fresh")
    single = hrc_asp.train("a2c", "airplane", episodes=10).policy.save(tmp / "a2c")
    robot = RobotPPO("airplane", seed=0, n_steps=32, batch_size=32, n_epochs=1).learn(steps=64)
    hrc = robot.policy.save(tmp / "robot",
                            trained_on={"problem": "airplane", **robot.policy.trained_on})
    return single, hrc


def _play(robot) -> dict:
    return play_team_episode(hrc_assembly_v0.parallel_env(), robot, None, seed=0)


def test_single_agent_and_hrc_policies_share_one_layout(fresh):
    single, hrc = fresh
    for folder in fresh:
        assert sorted(p.name for p in folder.iterdir()) == sorted([POLICY_FILE, WEIGHTS_FILE])
    single_meta = json.loads((single / POLICY_FILE).read_text())
    hrc_meta = json.loads((hrc / POLICY_FILE).read_text())
    assert set(single_meta) == {"algorithm", "policy", "weights"}
    assert set(hrc_meta) == {"algorithm", "policy", "weights", TRAINED_ON}
    assert single_meta["weights"] == hrc_meta["weights"] == WEIGHTS_FILE
    assert set(single_meta["policy"]) == set(hrc_meta["policy"]) == {
        "class", "observation_space", "action_space", "kwargs"}
    assert (single_meta["algorithm"], hrc_meta["algorithm"]) == ("a2c", "ppo")
    assert hrc_meta[TRAINED_ON] == {
        "problem": "airplane", "mode": "robot", "timesteps": 64, "seed": 0,
        "hyperparameters": {**RobotPPO.defaults, "n_steps": 32, "batch_size": 32, "n_epochs": 1},
        "observation_shape": [35]}


def test_one_reader_loads_both_kinds(fresh):
    single, hrc = fresh
    assert load_policy(single).algorithm == "a2c"
    policy = load_policy(hrc)
    team = load_team_policy(hrc)
    assert team.trained_on == policy.trained_on and team.trained_on["mode"] == "robot"
    assert type(team.network) is type(policy.network)


def test_the_saved_hrc_robot_checks_the_spaces_it_is_given(fresh):
    policy = load_policy(fresh[1])
    assert isinstance(policy, SB3Policy) and policy.algorithm == "ppo"
    env = hrc_assembly_v0.parallel_env()
    policy.check_spaces(env.observation_space("robot")["observation"], env.action_space("robot"))
    with pytest.raises(PolicyFileError, match="does not fit"):
        policy.check_spaces(AssemblySequenceEnv(AIRPLANE).observation_space, None)


def test_the_saved_hrc_robot_saved_again_plays_the_same(fresh, tmp_path):
    played = _play(robot_policy(str(fresh[1]), AIRPLANE))
    folder = load_policy(fresh[1]).save(tmp_path / "robot")
    assert sorted(p.name for p in folder.iterdir()) == sorted([POLICY_FILE, WEIGHTS_FILE])
    policy = load_team_policy(folder)
    assert policy.trained_on == load_policy(fresh[1]).trained_on
    again = _play(policy)
    assert (again["makespan"], again["sequence"]) == (played["makespan"], played["sequence"])


def test_an_hrc_folder_without_its_weights_is_a_clear_error(fresh, tmp_path):
    folder = tmp_path / "robot"
    shutil.copytree(fresh[1], folder)
    (folder / WEIGHTS_FILE).unlink()
    for load in (load_policy, load_team_policy):
        with pytest.raises(PolicyFileError, match=WEIGHTS_FILE) as error:
            load(folder)
        assert str(error.value).startswith(str(folder)) and "\n" not in str(error.value)


@pytest.mark.parametrize("name", ["dqn", "qlearning", "a2c"])
def test_a_single_agent_policy_is_not_taken_for_an_hrc_robot(name, tmp_path):
    # a2c is a MaskablePPO network too: what it was trained on tells it apart
    folder = hrc_asp.train(name, "airplane", episodes=10).policy.save(tmp_path / name)
    with pytest.raises(PolicyFileError, match=r"not a (MaskablePPO|human-robot) policy"):
        load_team_policy(folder)


def test_sequence_of_an_hrc_policy_says_what_it_is(fresh, capsys):
    assert main(["sequence", str(fresh[1])]) == 2
    err = capsys.readouterr().err.strip()
    assert "a human-robot policy" in err and "hrc-asp play --robot" in err and "\n" not in err
