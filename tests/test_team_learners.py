"""The contract of every team learner (robot-ppo, pair-ppo, robot-greedy, robot-random):
determinism, save and load, hyperparameter checks, masks respected, a steps budget."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from stable_baselines3.common.logger import Logger

import hrc_asp
from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.errors import ConfigurationError
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT
from hrc_asp.policies import load_policy
from hrc_asp.policies.baselines import RandomPolicy
from hrc_asp.policies.learner import Learner
from hrc_asp.policies.team import (
    GreedyRobotPolicy,
    RobotGreedy,
    RobotRandom,
    TeamEpisodeRecord,
)
from hrc_asp.policies.team.baselines import waiting_work
from hrc_asp.policies.team.ppo import PairPPO, RobotPPO

torch.set_num_threads(1)
#: A few gradient steps: the learning is not what is tested.
TINY_PPO = {"n_steps": 32, "batch_size": 32, "n_epochs": 1, "net_arch": [8]}
LEARNERS: dict[type[Learner], dict] = {
    RobotPPO: TINY_PPO, PairPPO: TINY_PPO, RobotGreedy: {}, RobotRandom: {}}
#: Stochastic task times, so that every learner's log depends on its seed.
OPTIONS = {"rules": TeamRules(stochastic=True)}
STEPS = 96


def learn(learner: type[Learner], seed: int = 0, steps: int = STEPS, telemetry=None):
    return learner("airplane", seed, env_kwargs=OPTIONS, **LEARNERS[learner]).learn(
        steps=steps, telemetry=telemetry)


@pytest.fixture(scope="module")
def results():
    """Each learner's result for seed 0 (trained once for the module)."""
    return {learner: learn(learner) for learner in LEARNERS}


def team_states(seed: int = 0, episodes: int = 3) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(agent, observation vector, mask) of both agents in random masked team episodes."""
    env = hrc_assembly_v0.parallel_env(invalid_action="raise", **OPTIONS)
    rng = np.random.default_rng(seed)
    states = []
    for episode in range(episodes):
        observations, _ = env.reset(seed=seed + episode)
        while env.agents:
            actions = {}
            for agent in env.agents:
                mask = observations[agent]["action_mask"].astype(bool)
                states.append((agent, observations[agent]["observation"], mask))
                actions[agent] = int(rng.choice(np.flatnonzero(mask)))
            observations, *_ = env.step(actions)
    return states


ids = [learner.name for learner in LEARNERS]


@pytest.mark.parametrize("learner", list(LEARNERS), ids=ids)
def test_the_learner_is_a_team_learner_with_steps(learner):
    assert learner.budget_unit == "steps" and learner.invalid_action == "raise"
    assert learner.name in ("robot-ppo", "pair-ppo", "robot-greedy", "robot-random")
    env = learner.make_env("airplane", **OPTIONS)
    assert env.unwrapped.invalid_action == "raise" and env.unwrapped.team.rules.stochastic


@pytest.mark.parametrize("learner", list(LEARNERS), ids=ids)
def test_same_seed_same_records(learner, results):
    first = results[learner]
    assert first.algorithm == learner.name
    assert first.records and all(isinstance(r, TeamEpisodeRecord) for r in first.records)
    again = learn(learner)
    assert again.records == first.records
    if learner in (RobotPPO, PairPPO):  # the same network too, not only the same log
        for a, b in zip(first.policy.network.parameters(), again.policy.network.parameters(),
                        strict=True):
            assert torch.equal(a, b)
    assert learn(learner, seed=1).records != first.records


@pytest.mark.parametrize("learner", list(LEARNERS), ids=ids)
def test_hrc_asp_train_is_the_same_call_for_a_team_learner(learner, results):
    """A team learner trains through the registry and ``hrc_asp.train`` like any other; the
    setting becomes the rules' task times."""
    assert learner.name in hrc_asp.policies.learner_names(
        "pair" if learner is PairPPO else "robot")
    result = hrc_asp.train(learner.name, "airplane", steps=STEPS, seed=0, setting="stochastic",
                           **LEARNERS[learner])
    assert result.records == results[learner].records
    with pytest.raises(ConfigurationError, match="counts its budget in steps"):
        hrc_asp.train(learner.name, "airplane", episodes=5)
    with pytest.raises(ConfigurationError, match="need setting='stochastic'"):
        hrc_asp.train(learner.name, "airplane", steps=STEPS, env_kwargs=OPTIONS)


@pytest.mark.parametrize("learner", list(LEARNERS), ids=ids)
def test_the_records_are_the_finished_episodes(learner, results):
    records = results[learner].records
    assert [r.episode for r in records] == list(range(len(records)))
    assert all(r.finished and r.makespan > 0 and 0 < r.peak_fatigue < 1 and r.steps >= 1
               and r.conflicts >= 0 and math.isfinite(r.reward) for r in records)
    copies = PairPPO.copies if learner is PairPPO else 1
    steps = max(STEPS, LEARNERS[learner].get("n_steps", 0) * 2 * copies)  # a whole rollout
    assert sum(r.steps for r in records) <= steps
    assert set(records[0].as_row()) == {
        "episode", "makespan", "unwanted", "finished", "peak_fatigue", "conflicts",
        "invalid_actions", "steps", "reward"}


@pytest.mark.parametrize("learner", list(LEARNERS), ids=ids)
def test_masks_are_respected(learner, results):
    """The environments run under "raise" (a single invalid action would have stopped the
    run); the records count none, and the policy picks valid actions only."""
    assert all(r.invalid_actions == 0 for r in results[learner].records)
    policy = results[learner].policy
    for agent, observation, mask in team_states():
        if agent == ROBOT or learner is PairPPO:
            assert mask[policy.act(observation, mask)]


@pytest.mark.parametrize("learner", list(LEARNERS), ids=ids)
def test_saved_and_loaded_the_policy_acts_the_same(learner, results, tmp_path):
    policy = results[learner].policy
    folder = policy.save(tmp_path / learner.name)
    loaded = load_policy(folder)
    assert isinstance(loaded, learner.policy_class)
    assert loaded.trained_on == policy.trained_on and loaded.trained_on["mode"] in (
        "robot", "pair")
    # A loaded random policy draws from a fixed seed (its folder holds nothing to seed it).
    reference = RandomPolicy(RandomPolicy.LOADED_SEED) if learner is RobotRandom else policy
    for _, observation, mask in team_states():
        assert loaded.act(observation, mask) == reference.act(observation, mask)


@pytest.mark.parametrize("learner", list(LEARNERS), ids=ids)
def test_hyperparameters_are_checked(learner):
    message = (f"unknown {learner.name} hyperparameter 'learning_rat'" if learner.defaults
               else f"{learner.name} takes no hyperparameters, got 'learning_rat'")
    with pytest.raises(ConfigurationError, match=message):
        learner("airplane", learning_rat=0.1)
    assert learner("airplane").hyperparameters == dict(learner.defaults)
    if learner.defaults:
        with pytest.raises(ConfigurationError, match="'n_steps' must be of the type"):
            learner("airplane", n_steps="many")
        assert learner("airplane", n_steps=64).hyperparameters == {
            **learner.defaults, "n_steps": 64}


@pytest.mark.parametrize("learner", list(LEARNERS), ids=ids)
def test_an_episode_budget_is_refused(learner):
    with pytest.raises(ConfigurationError,
                       match=f"{learner.name} counts its budget in steps, not episodes"):
        learner("airplane").learn(episodes=10)


@pytest.mark.parametrize("learner", list(LEARNERS), ids=ids)
def test_the_learner_sets_the_invalid_action_rule_itself(learner):
    with pytest.raises(ConfigurationError, match="sets the environment's invalid_action"):
        learner("airplane", env_kwargs={"invalid_action": "penalize"}).learn(steps=8)
    env = (hrc_assembly_v0.parallel_env if learner is PairPPO else RobotAssistEnv)(
        problem="airplane", invalid_action="penalize")
    with pytest.raises(ConfigurationError, match="invalid_action='raise'"):
        learner(env)


@pytest.mark.parametrize("learner", [RobotPPO, RobotGreedy], ids=["robot-ppo", "robot-greedy"])
def test_a_given_environment_trains_like_the_problem(learner):
    env = RobotAssistEnv("airplane", invalid_action="raise", **OPTIONS)
    given = learner(env, 0, **LEARNERS[learner]).learn(steps=STEPS)
    assert given.records == learn(learner).records


def test_team_ppo_telemetry_records_the_final_infos():
    class Recorded:
        def __init__(self) -> None:
            self.logger = Logger(None, [])
            self.values: dict[str, list[float]] = {}

        def record(self, key: str, value: float) -> None:
            self.values.setdefault(key, []).append(value)

        def dump(self, step: int | None = None) -> None:
            pass

    for learner in (RobotPPO, PairPPO):
        telemetry = Recorded()
        result = learn(learner, telemetry=telemetry)
        assert result.records == learn(learner).records  # the same with telemetry
        makespans = telemetry.values["episode/makespan"]
        # the final info's makespan, not the reset's 0 that SuperSuit merges over it
        assert makespans and all(m > 0 for m in makespans)
        assert all(f == 1.0 for f in telemetry.values["episode/finished"])
        if learner is RobotPPO:
            assert makespans == [r.makespan for r in result.records]


def test_the_greedy_robot_acts_from_its_observation_as_from_the_team(airplane):
    """The greedy robot's choice from the observation vector and mask is the rule on the
    team's own state: most waiting work, then the robot's quicker task, then the lower index."""
    tail = waiting_work(airplane)
    robot = GreedyRobotPolicy(airplane)
    for human_model, options in ((None, {}), ("fatigued-fast", OPTIONS)):
        env = hrc_assembly_v0.parallel_env(human_model=human_model, invalid_action="raise",
                                           **options)
        decisions = 0
        for seed in range(6):
            observations, _ = env.reset(seed=seed)
            team = env.team
            rng = np.random.default_rng(seed)
            while env.agents:
                obs = observations[ROBOT]
                mask = obs["action_mask"].astype(bool)
                tasks = np.flatnonzero(mask[:-1])
                want = team.wait if not tasks.size else int(max(
                    tasks, key=lambda a: (tail[a], -team.expected_time(ROBOT, int(a)), -a)))
                assert robot.act(obs["observation"], mask) == want
                assert robot.action_for(team.done_mask, team.tools[ROBOT], mask) == want
                decisions += bool(tasks.size)
                # a random robot drives the episode, so the states vary
                action = int(rng.choice(np.flatnonzero(mask)))
                observations, *_ = env.step({ROBOT: action,
                                             HUMAN: team.simulated_human_action(action)})
        assert decisions > 20


def test_the_greedy_robot_reads_a_dict_observation_as_its_vector(airplane):
    robot = GreedyRobotPolicy(airplane)
    env = RobotAssistEnv("airplane", invalid_action="raise", observation_format="dict")
    observation, info = env.reset(seed=0)
    done = False
    while not done:
        action = robot.act(observation, info["action_mask"])
        assert action == robot.act(observation["observation"], info["action_mask"])
        observation, _, done, truncated, info = env.step(action)
        assert not truncated
    assert info["finished"]
