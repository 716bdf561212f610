"""The model-based robot: its posterior over the partner, its plans, what it may read."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import hrc_asp
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.errors import PolicyFileError
from hrc_asp.humans import FatiguedHuman
from hrc_asp.policies import learner_names
from hrc_asp.policies.team import GreedyRobotPolicy, TeamEpisodeRecord
from hrc_asp.policies.team.model_based import (
    ModelBasedRobotPolicy,
    RobotModelBased,
    view_from_observation,
)
from hrc_asp.policies.team.model_based_family import FIELDS
from hrc_asp.policies.team.model_based_posterior import PartnerPosterior
from hrc_asp.policies.team.model_based_sim import TeamView

#: The robot's best response beside the fatigued human on the airplane (an exhaustive
#: enumeration of its decisions through RobotAssist-v0, at most 3 WAITs).
BEST_RESPONSE_FATIGUED = 47.71247795626934


def _posterior_beside(human: str, episodes: int) -> tuple[PartnerPosterior, float]:
    """The posterior after the greedy robot's ``episodes`` assemblies beside ``human``, and
    its prior mean fatigue rate."""
    env = RobotAssistEnv("airplane", human_model=human)
    _, info = env.reset(seed=0)
    posterior = PartnerPosterior(env.problem, env.team.rules, 200, np.random.default_rng(0))
    prior = posterior.mean()["fatigue_rate"]
    robot = GreedyRobotPolicy(env.problem)
    for _ in range(episodes):
        view = TeamView.of(env.team)
        while True:
            action = robot.action_for(env.team.done_mask, env.team.tools["robot"],
                                      info["action_mask"])
            _, _, terminated, truncated, info = env.step(action)
            after = TeamView.of(env.team)
            posterior.update(view, action, after)
            view = after
            if terminated or truncated:
                posterior.judge(after, bool(info["unwanted"]))
                break
        _, info = env.reset()
    return posterior, prior


@pytest.mark.parametrize(("human", "rate"), [("fatigued-fast", 0.04), ("fatigued-slow", 0.01)])
def test_the_posterior_moves_toward_the_partners_fatigue_rate(human, rate):
    posterior, prior = _posterior_beside(human, 3)
    mean = posterior.mean()["fatigue_rate"]
    assert abs(mean - rate) < 0.5 * abs(prior - rate)
    assert abs(mean - rate) < 0.1 * rate


def test_beside_the_fatigued_human_it_reaches_the_best_response_by_assembly_11():
    result = RobotModelBased("airplane", seed=0,
                             env_kwargs={"human_model": "fatigued"}).learn(steps=100)
    window = result.records[10:20]
    assert len(window) == 10
    mean = np.mean([r.makespan for r in window])
    assert mean <= 1.02 * BEST_RESPONSE_FATIGUED
    assert not any(r.unwanted for r in window)
    assert abs(result.belief["mean"]["fatigue_rate"] - 0.02) < 0.002


class _Sealed(FatiguedHuman):
    """A fatigued human whose inside only the dynamics may read: anything but its fatigue,
    read from a robot's code (the policies), raises."""

    name = "sealed"
    #: The modules that run the team's dynamics and the human itself.
    insiders = ("hrc_asp.humans", "hrc_asp.mdp", "hrc_asp.envs", "copy")

    def __getattribute__(self, attribute):
        if attribute != "fatigue" and not attribute.startswith("__"):
            caller = sys._getframe(1).f_globals.get("__name__", "")
            if not caller.startswith(_Sealed.insiders):
                raise AssertionError(f"{caller} read the human's {attribute!r}")
        return super().__getattribute__(attribute)


def test_the_robot_reads_nothing_of_its_partner_but_what_it_observes():
    env = RobotAssistEnv("airplane", human_model=_Sealed)
    with pytest.raises(AssertionError, match="read the human's 'options'"):
        env.team.human.options  # noqa: B018 - the trap works
    result = RobotModelBased("airplane", seed=1, partners=2, particles=50,
                             env_kwargs={"human_model": _Sealed}).learn(steps=10)
    assert result.records and all(r.finished for r in result.records)


def test_the_same_seed_gives_the_same_log():
    def log(seed):
        learner = RobotModelBased("airplane", seed=seed, particles=60, partners=3,
                                  env_kwargs={"human_model": "boltzmann-fatigued"})
        result = learner.learn(steps=12)
        return [r.as_row() for r in result.records], result.belief

    assert log(4) == log(4)


def test_train_reaches_it_and_its_policy_acts_from_the_observation(tmp_path):
    assert "robot-model-based" in learner_names("robot")
    result = hrc_asp.train("robot-model-based", "airplane", steps=6, seed=2, particles=40,
                           partners=2, env_kwargs={"human_model": "adaptive"})
    assert result.records and all(isinstance(r, TeamEpisodeRecord) for r in result.records)
    assert set(result.belief["mean"]) == {*FIELDS, "adaptability", "beta"}
    policy = result.policy
    assert isinstance(policy, ModelBasedRobotPolicy)
    env = RobotAssistEnv("airplane", human_model="adaptive")
    observation, info = env.reset(seed=5)
    for _ in range(env.max_steps):
        observation, _, terminated, truncated, info = env.step(
            policy.act(observation, info["action_mask"]))
        if terminated or truncated:
            break
    assert info["finished"]
    with pytest.raises(PolicyFileError, match="not saved"):
        policy.save(tmp_path / "robot")


def test_the_observation_vector_gives_the_observable_state():
    env = RobotAssistEnv("airplane", human_model="fatigued")
    observation, info = env.reset(seed=0)
    robot = GreedyRobotPolicy(env.problem)
    for _ in range(3):
        observation, _, _, _, info = env.step(robot.act(observation, info["action_mask"]))
        team = env.team
        view = view_from_observation(env.problem, observation)
        assert view.done_mask == team.done_mask
        assert view.clock == pytest.approx(team.clock, rel=1e-5)
        assert view.fatigue == pytest.approx(team.human.fatigue, rel=1e-5)
        assert view.setups == team.setups
        assert set(view.running()) == set(team.running)
        for agent, work in team.running.items():
            assert view.running()[agent].end == pytest.approx(work.end, rel=1e-5)
