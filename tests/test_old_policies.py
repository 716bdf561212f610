"""Policies saved by earlier versions still load, and act as they did when saved.

``tests/data/old_policies`` holds such folders: single-agent policies (``policy.json`` without a
``"weights"`` entry, beside ``weights.pt`` or ``qtable.npz``, and the ``problem.toml`` and
``environment.json`` that ``hrc-asp train`` adds) and an HRC robot policy (``policy.json``
beside ``weights.pt``, the layout of every policy). Each must give the output it gave when it
was saved.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

import hrc_asp
from hrc_asp.cli import main
from hrc_asp.envs import AssemblySequenceEnv, hrc_assembly_v0
from hrc_asp.errors import PolicyFileError
from hrc_asp.policies import load_policy
from hrc_asp.policies.baselines import RandomPolicy
from hrc_asp.policies.saved import POLICY_FILE, TRAINED_ON, WEIGHTS_FILE
from hrc_asp.policies.sb3_policy import SB3Policy
from hrc_asp.policies.team import load_team_policy, play_team_episode, robot_policy
from hrc_asp.policies.team.ppo import RobotPPO

OLD = Path(__file__).parent / "data" / "old_policies"

#: ``hrc-asp sequence <folder>``: exit code and output, as the earlier code printed them.
SEQUENCES = {
    "a2c": (0, "72.5 t.u.: 1 6 8 3 2 4 5 7"),
    "dqn": (0, "70 t.u.: 7 8 1 6 2 4 5 3 (unwanted)"),
    "rainbow": (1, "the policy did not finish the assembly (did [8])"),
    "qlearning": (0, "69.5 t.u.: 1 2 3 4 5 6 8 7"),
}
#: The saved HRC robot with the model's human, reset with seed 0.
ROBOT_MAKESPAN = 54.82700422373825
ROBOT_SEQUENCE = [8, 1, 7, 2, 4, 3, 5, 6]
ROBOT_FACTS = {"problem": "airplane", "mode": "robot", "timesteps": 256, "seed": 0,
               "human_model": None, "human_options": {}, "stochastic": False,
               "observation_shape": [35]}


def test_every_fixture_is_covered():
    assert sorted(p.name for p in OLD.iterdir()) == sorted([*SEQUENCES, "random", "hrc_robot"])


def _sequence(folder: Path, capsys) -> tuple[int, str]:
    capsys.readouterr()
    code = main(["sequence", str(folder)])
    return code, capsys.readouterr().out.strip()


@pytest.mark.parametrize("name", list(SEQUENCES))
def test_an_old_single_agent_policy_gives_its_sequence(name, capsys):
    assert _sequence(OLD / name, capsys) == SEQUENCES[name]
    policy = load_policy(OLD / name)
    assert policy.algorithm == name and policy.trained_on is None


def test_an_old_random_policy_loads_and_replays_the_same_sequence(capsys):
    """A loaded random policy draws from a fixed seed: replaying it is reproducible (when it
    was saved it drew from fresh entropy, so there is no earlier output to compare with)."""
    assert isinstance(load_policy(OLD / "random"), RandomPolicy)
    first = _sequence(OLD / "random", capsys)
    match = re.fullmatch(r"\d+(\.\d+)? t\.u\.: ([1-8 ]+)( \(unwanted\))?", first[1])
    assert first[0] == 0 and match, first
    assert sorted(map(int, match.group(2).split())) == list(range(1, 9))
    assert _sequence(OLD / "random", capsys) == first


def _play(robot) -> dict:
    return play_team_episode(hrc_assembly_v0.parallel_env(), robot, None, seed=0)


def test_the_saved_hrc_robot_plays_as_it_did(airplane):
    robot = robot_policy(str(OLD / "hrc_robot"), airplane)
    summary = _play(robot)
    assert summary["makespan"] == ROBOT_MAKESPAN
    assert summary["sequence"] == ROBOT_SEQUENCE
    assert robot.trained_on == ROBOT_FACTS


def test_the_saved_hrc_robot_is_read_by_the_one_reader(airplane):
    policy = load_policy(OLD / "hrc_robot")
    assert isinstance(policy, SB3Policy) and policy.algorithm == "ppo"
    assert policy.trained_on == ROBOT_FACTS
    env = hrc_assembly_v0.parallel_env()
    policy.check_spaces(env.observation_space("robot")["observation"], env.action_space("robot"))
    with pytest.raises(PolicyFileError, match="does not fit"):
        policy.check_spaces(AssemblySequenceEnv(airplane).observation_space, None)


def test_the_saved_hrc_robot_saved_again_plays_the_same(tmp_path):
    folder = load_policy(OLD / "hrc_robot").save(tmp_path / "robot")
    assert sorted(p.name for p in folder.iterdir()) == sorted([POLICY_FILE, WEIGHTS_FILE])
    policy = load_team_policy(folder)
    assert policy.trained_on == ROBOT_FACTS
    summary = _play(policy)
    assert (summary["makespan"], summary["sequence"]) == (ROBOT_MAKESPAN, ROBOT_SEQUENCE)


def test_an_hrc_folder_without_its_weights_is_a_clear_error(tmp_path):
    folder = tmp_path / "robot"
    shutil.copytree(OLD / "hrc_robot", folder)
    (folder / WEIGHTS_FILE).unlink()
    for load in (load_policy, load_team_policy):
        with pytest.raises(PolicyFileError, match=WEIGHTS_FILE) as error:
            load(folder)
        assert str(error.value).startswith(str(folder)) and "\n" not in str(error.value)


@pytest.mark.parametrize("name", ["dqn", "qlearning", "a2c"])
def test_a_single_agent_policy_is_not_taken_for_an_hrc_robot(name):
    # a2c is a MaskablePPO network too: what it was trained on tells it apart
    with pytest.raises(PolicyFileError, match=r"not a (MaskablePPO|human-robot) policy"):
        load_team_policy(OLD / name)


def test_sequence_of_an_hrc_policy_says_what_it_is(capsys):
    assert main(["sequence", str(OLD / "hrc_robot")]) == 2
    err = capsys.readouterr().err.strip()
    assert "a human-robot policy" in err and "hrc-asp play --robot" in err and "\n" not in err


# ---------------------------------------------------------------- one layout for both kinds


@pytest.fixture(scope="module")
def fresh(tmp_path_factory) -> tuple[Path, Path]:
    """A freshly saved single-agent (A2C) policy and HRC robot policy (tiny budgets)."""
    tmp = tmp_path_factory.mktemp("fresh")
    single = hrc_asp.train("a2c", "airplane", episodes=10).policy.save(tmp / "a2c")
    robot = RobotPPO("airplane", seed=0, n_steps=32, batch_size=32, n_epochs=1).learn(steps=64)
    hrc = robot.policy.save(tmp / "robot",
                            trained_on={"problem": "airplane", **robot.policy.trained_on})
    return single, hrc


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
