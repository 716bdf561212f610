"""An episode cut off unfinished is neither wanted nor unwanted, wherever its verdict is read."""

from __future__ import annotations

import numpy as np
import pytest
from problems import AIRPLANE

from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.mdp.verdict import VERDICTS, info_verdict, verdict
from hrc_asp.policies.team.baselines import RobotGreedy
from hrc_asp.policies.team.records import team_record


def test_the_three_verdicts():
    assert [verdict(True, False), verdict(True, True)] == ["wanted", "unwanted"]
    assert verdict(False, False) == verdict(False, True) == "cut off" == VERDICTS[2]


def play(env):
    observations, infos = env.reset(seed=0)
    while env.agents:
        observations, *_, infos = env.step(
            {a: int(np.flatnonzero(observations[a]["action_mask"])[0]) for a in env.agents})
    return infos["robot"]


@pytest.mark.parametrize("max_cycles", [1, 3])
def test_a_truncated_team_episode_is_cut_off_not_wanted(max_cycles):
    env = hrc_assembly_v0.parallel_env(human_model="preference", max_cycles=max_cycles)
    info = play(env)
    assert not info["finished"] and not info["unwanted"]
    assert info_verdict(info) == "cut off"
    record = team_record(0, info, max_cycles, 0.0)
    assert record.verdict == "cut off" and record.as_row()["finished"] is False
    assert info_verdict(play(hrc_assembly_v0.parallel_env(human_model="preference"))) in (
        "wanted", "unwanted")


def test_a_robot_learners_cut_off_episodes_are_recorded_as_cut_off():
    result = RobotGreedy(AIRPLANE, 0, env_kwargs={"human_model": "preference",
                                                  "max_steps": 1}).learn(steps=3)
    assert result.records and {r.verdict for r in result.records} == {"cut off"}
    env = RobotAssistEnv(human_model="preference", max_steps=1)
    _, info = env.reset(seed=0)
    *_, truncated, info = env.step(int(np.flatnonzero(info["action_mask"])[0]))
    assert truncated and info_verdict(info) == "cut off"


def test_the_team_study_refuses_an_evaluation_cut_off_unfinished(monkeypatch, tmp_path):
    """The study's unwanted rate counts finished assemblies: a cut-off one would have counted
    as wanted."""
    from hrc_asp.experiments.teams.trial import HRCTrial
    from hrc_asp.mdp.rules import TeamRules

    cut_short = hrc_assembly_v0.parallel_env

    def short(*args, **kwargs):
        return cut_short(*args, **{**kwargs, "max_cycles": 2})

    monkeypatch.setattr(hrc_assembly_v0, "parallel_env", short)
    trial = HRCTrial(seed=0, problem="airplane", human_model=None, human_options={},
                     rules=TeamRules(), robot_steps=64, joint_steps=64, episodes=1)
    with pytest.raises(RuntimeError, match=r"^random robot, seed 0, episode 0: the episode was "
                                           r"cut off unfinished"):
        trial.produce(tmp_path)
