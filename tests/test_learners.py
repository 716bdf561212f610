"""The learner contract, for every registered single-agent learner: the registry finds it, the
same seed gives the same log by every path (``hrc_asp.train``, ``hrc-asp train``'s
``episodes.csv``, a study trial), its policy saves and loads, its hyperparameters are checked,
its masks hold and its environment has its invalid-action rule."""

from __future__ import annotations

import csv
import functools
import subprocess
import sys

import numpy as np
import pytest

import hrc_asp
from hrc_asp.cli import main
from hrc_asp.envs import AssemblySequenceEnv
from hrc_asp.envs.assembly_sequence import INVALID_ACTION_MODES
from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.paper import StudyConfig, Trial
from hrc_asp.policies import (
    LEARNERS,
    LOG_COLUMNS,
    PAPER_ALGORITHMS,
    Learner,
    Policy,
    get_learner,
    learner_names,
    load_policy,
    log_rows,
    rollout,
)
from hrc_asp.policies.learner import BUDGET_UNITS
from hrc_asp.policies.registry import slowest_first

SINGLE = learner_names("single")
#: Tiny budgets: a few gradient steps each, so that the weights are not the initial ones.
TINY: dict[str, dict] = {
    "qlearning": {},
    "dqn": {"learning_starts": 16, "batch_size": 8, "buffer_size": 200},
    "a2c": {"n_steps": 16},
    "ppo": {"n_steps": 32, "batch_size": 16, "n_epochs": 1},
    "rainbow": {"learning_starts": 16, "batch_size": 8, "buffer_size": 200},
    "rainbow-masked": {"learning_starts": 16, "batch_size": 8, "buffer_size": 200},
    "model-based": {},
    "model-based-episode": {},
    "random": {},
    "greedy": {},
}
EPISODES = 10
#: Learners whose numbers changed with the independent seed streams: their trials made before
#: must be rerun, so their version is at least 2.
SEEDED_AGAIN = ("qlearning", "dqn", "a2c", "ppo", "rainbow", "rainbow-masked", "random", "greedy")


@functools.cache
def trained(name: str):
    return hrc_asp.train(name, "airplane", episodes=EPISODES, **TINY[name])


def test_tiny_settings_cover_every_single_agent_learner():
    assert set(TINY) == set(SINGLE)


# ---------------------------------------------------------------- the registry


@pytest.mark.parametrize("name", list(LEARNERS))
def test_every_entry_names_a_learner_class_of_its_name(name):
    entry = LEARNERS[name]
    cls = get_learner(name)
    assert issubclass(cls, Learner) and cls is entry.load()
    assert cls.name == name and entry.agents in ("single", "robot", "pair")
    assert issubclass(cls.policy_class, Policy)
    assert cls.invalid_action in INVALID_ACTION_MODES and cls.budget_unit in BUDGET_UNITS
    assert isinstance(entry.cost, int) and not isinstance(entry.cost, bool)
    assert isinstance(cls.version, int) and cls.version >= 1
    assert name not in SEEDED_AGAIN or cls.version >= 2, name
    assert entry.description
    assert cls.__module__ == entry.target.partition(":")[0]


def test_a2c_and_ppo_are_classes_of_their_own_modules():
    assert LEARNERS["ppo"].target == "hrc_asp.policies.ppo:PPO"
    assert LEARNERS["a2c"].target == "hrc_asp.policies.a2c:A2C"


def test_registry_knows_every_algorithm_and_its_mask_mode():
    assert set(PAPER_ALGORITHMS) <= set(SINGLE)
    assert {name: get_learner(name).invalid_action for name in SINGLE} == {
        name: "penalize" if name == "rainbow" else "raise" for name in SINGLE}
    with pytest.raises(ConfigurationError, match=r"unknown algorithm 'sarsa' \(known: qlearning"):
        get_learner("sarsa")
    with pytest.raises(ConfigurationError, match="'sarsa'"):
        hrc_asp.train("sarsa", "airplane", episodes=1)


def test_a_study_runs_the_slowest_learners_first():
    order = [trial.algorithm for trial in StudyConfig(
        algorithms=tuple(reversed(SINGLE)), settings=("deterministic",), seeds=(0,)).trials()]
    assert order == slowest_first(SINGLE)
    costs = [LEARNERS[name].cost for name in order]
    assert costs == sorted(costs, reverse=True) and len(set(costs)) == len(costs)
    assert order[0] == "rainbow" and order[-1] == "random"


def test_the_registry_and_the_command_line_import_no_learning_library():
    code = ("import sys, hrc_asp, hrc_asp.policies.registry as r; from hrc_asp.cli import "
            "build_parser; build_parser(); r.learner_names(); "
            "print(' '.join(m for m in ('torch', 'stable_baselines3', 'sb3_contrib') "
            "if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == ""


# ---------------------------------------------------------------- determinism


@pytest.mark.parametrize("name", SINGLE)
def test_same_seed_same_log(name):
    def run(seed: int):
        return hrc_asp.train(name, "airplane", episodes=EPISODES, seed=seed,
                             setting="stochastic", **TINY[name]).records

    first = run(5)
    assert len(first) == EPISODES
    assert run(5) == first
    assert run(6) != first


@pytest.mark.parametrize("name", SINGLE)
def test_hrc_asp_train_gives_the_episode_log_of_hrc_asp_train(name, tmp_path, capsys):
    """The same seed, the same records: ``hrc_asp.train`` and ``OUT/episodes.csv``."""
    out = tmp_path / "policy"
    settings = [f"{key}={value}" for key, value in TINY[name].items()]
    argv = ["train", name, "--episodes", str(EPISODES), "--seed", "3", "--out", str(out)]
    assert main([*argv, *(word for s in settings for word in ("--set", s))]) == 0
    capsys.readouterr()
    with open(out / "episodes.csv", newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        assert tuple(reader.fieldnames or ()) == LOG_COLUMNS
        logged = list(reader)
    result = hrc_asp.train(name, "airplane", episodes=EPISODES, seed=3, **TINY[name])
    expected = log_rows(result.records, name, "deterministic", 3)
    assert logged == [{key: str(value) for key, value in row.items()} for row in expected]
    assert load_policy(out).algorithm == name


def test_the_cli_log_follows_the_setting_and_the_environment_options(tmp_path, capsys):
    out = tmp_path / "q"
    assert main(["train", "qlearning", "--episodes", "20", "--seed", "4", "--stochastic",
                 "--observe-history", "--out", str(out)]) == 0
    capsys.readouterr()
    with open(out / "episodes.csv", newline="", encoding="utf-8") as handle:
        logged = list(csv.DictReader(handle))
    result = hrc_asp.train("qlearning", "airplane", episodes=20, seed=4, setting="stochastic",
                           env_kwargs={"observe_history": True})
    assert logged == [{key: str(value) for key, value in row.items()}
                      for row in log_rows(result.records, "qlearning", "stochastic", 4)]
    assert {row["setting"] for row in logged} == {"stochastic"}
    assert any(r.assembly_time != r.deterministic_time for r in result.records)


@pytest.mark.parametrize("name", ["qlearning", "random", "a2c"])
def test_a_study_trial_logs_what_hrc_asp_train_returns(name):
    output = Trial(name, "stochastic", 2, 12, "airplane", dict(TINY[name])).produce()
    result = hrc_asp.train(name, "airplane", episodes=12, seed=2, setting="stochastic",
                           **TINY[name])
    assert output.rows == log_rows(result.records, name, "stochastic", 2)


@pytest.mark.parametrize("name", SINGLE)
def test_a_direct_call_and_a_study_train_with_the_same_defaults(name):
    cls = get_learner(name)
    trial = StudyConfig(algorithms=(name,), seeds=(0,), settings=("deterministic",)).trials()[0]
    assert trial.signature_facts()["hyperparameters"] == cls.defaults
    assert cls("airplane").hyperparameters == cls.defaults == cls.merged_hyperparameters()
    assert trained(name).hyperparameters == {**cls.defaults, **TINY[name]}


# ---------------------------------------------------------------- policies


def _states(env, seed: int = 0, episodes: int = 6):
    """(observation, mask) pairs of random valid episodes: states a policy may meet."""
    rng = np.random.default_rng(seed)
    states = []
    for episode in range(episodes):
        observation, info = env.reset(seed=seed + episode)
        while True:
            states.append((observation, info["action_mask"]))
            action = int(rng.choice(np.flatnonzero(info["action_mask"])))
            observation, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
    return states


@pytest.mark.parametrize("name", SINGLE)
def test_save_load_round_trip_acts_like_the_trained_policy(name, tmp_path):
    result = trained(name)
    folder = result.policy.save(tmp_path / name)
    loaded = load_policy(folder)
    assert loaded.algorithm == name
    assert not list(folder.glob("*.zip"))
    env = get_learner(name).make_env("airplane")
    if name == "random":  # nothing learned: any valid action
        for observation, mask in _states(env):
            assert mask[loaded.act(observation, mask)]
        return
    actions = [(result.policy.act(o, m), loaded.act(o, m)) for o, m in _states(env)]
    assert len(actions) >= 40
    assert all(trained == again for trained, again in actions), actions
    assert rollout(loaded, env, seed=0)["sequence"] == rollout(result.policy, env, seed=0)[
        "sequence"]


# ---------------------------------------------------------------- hyperparameters


@pytest.mark.parametrize("name", SINGLE)
def test_an_unknown_hyperparameter_raises_naming_it(name):
    cls = get_learner(name)
    why = "'no_such_key'" if cls.defaults else "takes no hyperparameters, got 'no_such_key'"
    with pytest.raises(ConfigurationError, match=why):
        cls("airplane", no_such_key=1)
    with pytest.raises(ConfigurationError, match=why):
        hrc_asp.train(name, "airplane", episodes=1, no_such_key=1)
    with pytest.raises(ConfigurationError, match=why):
        StudyConfig(algorithms=(name,), hyperparameters={"no_such_key": 1})


def _wrong_type(default: object) -> object:
    if isinstance(default, bool):
        return "yes"
    if isinstance(default, int | float):
        return "fast"
    if isinstance(default, str):
        return 3
    return 0.5  # a list


@pytest.mark.parametrize("name", [name for name in SINGLE if get_learner(name).defaults])
def test_a_hyperparameter_of_the_wrong_type_raises_naming_it(name):
    cls = get_learner(name)
    for key, default in cls.defaults.items():
        if default is None:  # takes anything
            continue
        with pytest.raises(ConfigurationError, match=f"hyperparameter '{key}' must be of the "
                                                     "type of its default"):
            cls("airplane", **{key: _wrong_type(default)})
    assert cls("airplane", **{k: v for k, v in cls.defaults.items()}).hyperparameters == \
        cls.defaults


@pytest.mark.parametrize("name", ["dqn", "a2c", "ppo"])
def test_an_unknown_activation_function_raises_before_training(name):
    with pytest.raises(ConfigurationError, match=f"{name} activation_fn must be one of"):
        get_learner(name)("airplane", activation_fn="sigmoid")


# ---------------------------------------------------------------- masks and environments


@pytest.mark.parametrize("name", SINGLE)
def test_masks_are_respected(name):
    """A masked learner's environment raises on an invalid action, so a finished run took
    none; unmasked Rainbow's counts them (penalized, the state unchanged)."""
    records = trained(name).records
    assert len(records) == EPISODES
    if get_learner(name).invalid_action == "raise":
        assert all(r.invalid_actions == 0 and r.finished and r.steps == 8 for r in records)
    else:
        assert sum(r.invalid_actions for r in records) > 0
        assert all(r.steps == 8 + r.invalid_actions for r in records if r.finished)


@pytest.mark.parametrize("name", SINGLE)
def test_the_learner_builds_its_environment_under_its_rule(name):
    cls = get_learner(name)
    env = cls.make_env("airplane", stochastic=True, observe_history=True)
    assert isinstance(env, AssemblySequenceEnv)
    assert env.invalid_action == cls.invalid_action and env.observe_history
    assert env.mdp.stochastic
    with pytest.raises(ConfigurationError, match="invalid_action"):
        cls("airplane", env_kwargs={"invalid_action": "terminate"}).env_factory()


@pytest.mark.parametrize("name", SINGLE)
def test_an_environment_with_another_invalid_action_rule_is_refused(name):
    cls = get_learner(name)
    other = "raise" if cls.invalid_action == "penalize" else "penalize"
    factory = functools.partial(AssemblySequenceEnv, "airplane", invalid_action=other)
    with pytest.raises(ConfigurationError, match=f"needs an environment with invalid_action="
                                                 f"'{cls.invalid_action}', got '{other}'"):
        cls(factory).learn(1)
    with pytest.raises(ConfigurationError, match="invalid_action"):
        cls(factory())
    own = functools.partial(AssemblySequenceEnv, "airplane", invalid_action=cls.invalid_action)
    with pytest.raises(ConfigurationError, match="env_kwargs are for an environment"):
        cls(own, env_kwargs={"stochastic": True})
    assert len(cls(own, **TINY[name]).learn(2).records) == 2


@pytest.mark.parametrize(("budget", "why"), [
    ({}, "exactly one budget"), ({"episodes": 2, "steps": 16}, "exactly one budget"),
    ({"steps": 16}, "counts its budget in episodes, not steps"),
    ({"episodes": 0}, "episodes must be a positive integer, got 0"),
    ({"episodes": True}, "episodes must be a positive integer, got True"),
])
def test_a_budget_is_one_positive_count_in_the_learners_unit(budget, why):
    with pytest.raises(ConfigurationError, match=why):
        get_learner("qlearning")("airplane").learn(**budget)


def test_train_takes_a_setting_not_a_stochastic_option():
    with pytest.raises(ConfigurationError, match="unknown setting 'windy'"):
        hrc_asp.train("random", "airplane", episodes=1, setting="windy")
    with pytest.raises(ConfigurationError, match="give the setting"):
        hrc_asp.train("random", "airplane", episodes=1, env_kwargs={"stochastic": True})
