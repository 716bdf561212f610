"""Every study's configuration checks its seeds and budgets the same way, in one place."""

from __future__ import annotations

import dataclasses
import re
from typing import Any

import pytest

from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.config import StudyConfigBase, TeamStudyConfig
from hrc_asp.experiments.cross_play import CrossPlayConfig
from hrc_asp.experiments.paper import StudyConfig
from hrc_asp.experiments.scaling import ScalingConfig
from hrc_asp.experiments.teams import HRCStudyConfig
from hrc_asp.experiments.tuning import TuneConfig
from hrc_asp.mdp.rules import TeamRules

#: Each study's configuration and the least it needs besides its defaults.
STUDIES: dict[type[StudyConfigBase], tuple[tuple[Any, ...], dict[str, Any]]] = {
    StudyConfig: ((), {}),
    ScalingConfig: ((), {}),
    HRCStudyConfig: ((), {}),
    CrossPlayConfig: ((), {"train_humans": ("fatigued",), "heldout_humans": ()}),
    TuneConfig: (("qlearning",), {}),
}
BUDGETS = {StudyConfig: ("episodes",), ScalingConfig: ("episodes",),
           HRCStudyConfig: ("robot_steps", "joint_steps", "episodes"),
           CrossPlayConfig: ("robot_steps", "episodes"), TuneConfig: ("episodes", "trials")}
CASES = [(study, name) for study, names in BUDGETS.items() for name in names]


def make(study: type[StudyConfigBase], **changes: Any) -> StudyConfigBase:
    args, given = STUDIES[study]
    return study(*args, **{**given, **changes})


@pytest.mark.parametrize("study", STUDIES)
def test_every_study_is_built_on_the_shared_base_and_takes_keywords(study):
    config = make(study)
    assert isinstance(config, StudyConfigBase)
    assert study.budgets == BUDGETS[study]
    assert {"seeds", "episodes"} <= {f.name for f in dataclasses.fields(config)}
    with pytest.raises(TypeError):
        study(*STUDIES[study][0], (0, 1))  # the seeds only by name


@pytest.mark.parametrize("study", STUDIES)
@pytest.mark.parametrize(("seeds", "message"), [
    ((), "at least one seed is needed"),
    ((-1,), "seed must be an integer from 0 to 4294967295, got -1"),
    ((True,), "seed must be an integer from 0 to 4294967295, got True"),
    ((0, 2**32), "seed must be an integer from 0 to 4294967295, got 4294967296"),
])
def test_every_study_refuses_bad_seeds_alike(study, seeds, message):
    with pytest.raises(ConfigurationError, match=f"^{re.escape(message)}$"):
        make(study, seeds=seeds)


@pytest.mark.parametrize(("study", "name"), CASES)
@pytest.mark.parametrize("value", [0, -5, True, 2.5, "100"])
def test_every_budget_is_a_positive_integer(study, name, value):
    message = f"{name} must be a positive integer, got {value!r}"
    with pytest.raises(ConfigurationError, match=f"^{re.escape(message)}$"):
        make(study, **{name: value})


@pytest.mark.parametrize("study", [StudyConfig, ScalingConfig])
def test_a_learners_trial_needs_the_report_window(study):
    with pytest.raises(ConfigurationError, match=r"^episodes must be an integer of at least "
                                                 r"100 \(the report averages the last 100\), "
                                                 "got 99$"):
        make(study, episodes=99)
    assert make(study, episodes=100).episodes == 100


@pytest.mark.parametrize("study", [HRCStudyConfig, CrossPlayConfig])
def test_the_team_studies_share_problem_robot_budget_and_rules(study):
    config = make(study, rules=TeamRules(conflict_rule="wait"), robot_steps=7)
    assert isinstance(config, TeamStudyConfig)
    facts = config.as_dict()
    assert "rules" not in facts  # the rules' fields stand beside the others
    assert TeamRules.from_dict(facts) == TeamRules(conflict_rule="wait")
    assert (facts["problem"], facts["robot_steps"], facts["episodes"]) == ("airplane", 7, 20)
    with pytest.raises(ConfigurationError, match=r"^rules must be a TeamRules, got 'wait'$"):
        make(study, rules="wait")
