"""The team's rules as one value: checked once, recorded, and given by the command line."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import hrc_asp
from hrc_asp.cli import build_parser, main
from hrc_asp.cli.common import team_rules
from hrc_asp.errors import ConfigurationError
from hrc_asp.humans import make_human
from hrc_asp.mdp.rules import CONFLICT_RULES, TeamRules
from hrc_asp.mdp.team import TeamAssembly


def test_the_defaults_are_the_documented_dynamics():
    rules = TeamRules()
    assert rules.as_dict() == {"stochastic": False, "std_fraction": 0.1,
                               "conflict_rule": "redecide", "fatigue_constraint": False}
    assert rules.redecide and CONFLICT_RULES[0] == rules.conflict_rule
    assert hrc_asp.TeamRules is TeamRules


def test_a_value_frozen_and_given_by_name():
    rules = TeamRules(conflict_rule="wait")
    with pytest.raises(dataclasses.FrozenInstanceError):
        rules.conflict_rule = "redecide"  # type: ignore[misc]
    with pytest.raises(TypeError):
        TeamRules(True)  # type: ignore[misc]
    assert rules == TeamRules(conflict_rule="wait") and hash(rules) == hash(TeamRules(
        conflict_rule="wait"))


@pytest.mark.parametrize(("field", "value", "message"), [
    ("conflict_rule", "coin flip", "conflict_rule must be one of redecide, wait, got 'coin flip'"),
    ("conflict_rule", None, "conflict_rule must be one of redecide, wait, got None"),
    ("fatigue_constraint", "yes", "fatigue_constraint must be true or false, got 'yes'"),
    ("fatigue_constraint", 1, "fatigue_constraint must be true or false, got 1"),
    ("stochastic", None, "stochastic must be true or false, got None"),
    ("std_fraction", -0.1, "std_fraction must be a finite number >= 0, got -0.1"),
    ("std_fraction", True, "std_fraction must be a finite number >= 0, got True"),
    ("std_fraction", float("nan"), "std_fraction must be a finite number >= 0, got nan"),
])
def test_a_wrong_field_is_refused_naming_it(field, value, message):
    with pytest.raises(ConfigurationError) as caught:
        TeamRules(**{field: value})
    assert str(caught.value) == message


def test_numpy_values_are_kept_as_python_values():
    rules = TeamRules(fatigue_constraint=np.bool_(True), stochastic=np.bool_(False),
                      std_fraction=np.float32(0.25))
    assert type(rules.fatigue_constraint) is bool and rules.fatigue_constraint
    assert type(rules.stochastic) is bool and not rules.stochastic
    assert type(rules.std_fraction) is float and rules.std_fraction == 0.25
    assert type(TeamRules(std_fraction=1).std_fraction) is float


def test_the_record_reads_back():
    rules = TeamRules(stochastic=True, std_fraction=0.2, conflict_rule="wait",
                      fatigue_constraint=True)
    assert TeamRules.from_dict(rules.as_dict()) == rules
    # A study record holds the rules beside its other settings; missing fields take defaults.
    assert TeamRules.from_dict({"problem": "airplane", "conflict_rule": "wait"}) == \
        TeamRules(conflict_rule="wait")
    assert rules.deterministic() == dataclasses.replace(rules, stochastic=False)


@pytest.mark.parametrize("rules", [
    TeamRules(), TeamRules(conflict_rule="wait"), TeamRules(fatigue_constraint=True),
    TeamRules(stochastic=True, std_fraction=0.25, conflict_rule="wait",
              fatigue_constraint=True),
], ids=["default", "wait", "constraint", "all"])
def test_the_command_line_gives_the_rules_back(rules):
    arguments = rules.command_arguments()
    assert (arguments == []) == (rules == TeamRules())
    args = build_parser().parse_args(["hrc-study", *arguments])
    assert team_rules(args) == rules


def test_a_spread_needs_stochastic_times(capsys):
    assert main(["hrc-study", "--std-fraction", "0.2"]) == 2
    assert "--std-fraction applies with --stochastic only" in capsys.readouterr().err


def test_the_team_takes_only_a_rules_value(airplane):
    human = make_human("preference", airplane)
    assert TeamAssembly(airplane, human).rules == TeamRules()
    with pytest.raises(ConfigurationError, match="rules must be a TeamRules, got 'wait'"):
        TeamAssembly(airplane, human, "wait")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="unexpected keyword argument 'stochastic'"):
        TeamAssembly(airplane, human, stochastic=True)  # type: ignore[call-arg]


def test_the_reports_describe_the_rules():
    assert TeamRules().label() == "conflict rule `redecide`, fatigue limit as verdict (penalty)"
    assert TeamRules(conflict_rule="wait", fatigue_constraint=True).description() == (
        "Conflict rule: `wait` (the robot waits for the next completion after losing a pick). "
        "Fatigue limit: a hard **constraint** (the human may not start a task that would end "
        "above it; it rests instead).")


@pytest.mark.parametrize(("robot", "human", "unwanted"), [(1, 8, True), (8, 1, False)])
def test_the_readme_says_how_a_team_is_judged_and_it_holds(robot, human, unwanted):
    """Preference rules are read on the team's start order, a common start the human's first:
    the README says so, and an adjacent rule (8, 1) is broken by the human's 8 and the robot's
    1 started at the same instant, not by the robot's 8 and the human's 1."""
    from pathlib import Path

    from problems import AIRPLANE

    from hrc_asp.envs.hrc_assembly_v0 import parallel_env
    from hrc_asp.problem.parts import AdjacentRule

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text(encoding="utf-8")
    assert "### Preference rules in a team" in readme
    section = readme.split("### Preference rules in a team", 1)[1].split("\n#", 1)[0]
    for claim in ("in the order it started", "human, then robot", "neither wanted nor unwanted"):
        assert claim in section, claim
    problem = AIRPLANE.replace(preferences=(AdjacentRule(first=8, then=1),))
    env = parallel_env(problem, human_model="preference", invalid_action="raise")
    observations, _ = env.reset(seed=0)
    index = problem.index_of
    observations, *_, infos = env.step({"robot": index[robot], "human": index[human]})
    assert env.sequence() == [human, robot]  # both started at 0.0
    assert env.schedule()["robot"][0][1] == env.schedule()["human"][0][1] == 0.0
    while env.agents:
        observations, *_, infos = env.step(
            {a: int(np.flatnonzero(observations[a]["action_mask"])[0]) for a in env.agents})
    assert infos["robot"]["finished"] and infos["robot"]["unwanted"] is unwanted
