"""The contract of every human model: the registry finds it (built-ins, presets, entry points,
``module:Class``), it is a HumanModel, it repeats its episode under a seed, and it refuses an
unknown or bad option with a message naming it; and where options come from (arguments, the
problem file's ``[human]`` table, distributions). Each model's equations are
``test_human_equations.py``'s."""

from __future__ import annotations

import math
import sys
import textwrap
from typing import ClassVar

import numpy as np
import pytest
from episodes import robot_assist_episode
from problems import AIRPLANE

from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.errors import ConfigurationError, PluginError
from hrc_asp.humans import (
    ENTRY_POINT_GROUP,
    FATIGUE_PRESETS,
    AdaptiveHuman,
    BoltzmannHuman,
    FatiguedHuman,
    HumanModel,
    PreferenceHuman,
    RandomizedHuman,
    get_human_model,
    human_model_names,
    make_human,
    register_human_model,
)

#: Every registered model (the built-ins, the presets and installed entry points).
MODELS = human_model_names()
#: Distributions for the randomized human's fatigue rates.
RANDOM = {"fatigue_rate": "uniform(0.01, 0.04)", "recovery_rate": "choice(0.025, 0.05, 0.1)"}


def numeric_options(name: str) -> list[str]:
    """The options of model ``name`` whose default is a number (not a flag or a name)."""
    options = make_human(name, AIRPLANE).options
    return [key for key, value in options.items()
            if isinstance(value, int | float) and not isinstance(value, bool)]


# ---------------------------------------------------------------- every registered model
@pytest.mark.parametrize("name", MODELS)
def test_every_model_is_a_human_model(name):
    model = get_human_model(name)
    assert issubclass(model, HumanModel) and model.name == name
    human = make_human(name, AIRPLANE)
    assert isinstance(human, model)
    assert set(model.defaults) <= set(human.options)  # a randomized one adds its inner's


@pytest.mark.parametrize("name", MODELS)
def test_every_model_repeats_its_episode_under_a_seed(name):
    """The human draws from the environment's seeded generator only."""
    assert robot_assist_episode(name, {}, 3, stochastic=True) == \
        robot_assist_episode(name, {}, 3, stochastic=True)


@pytest.mark.parametrize(("name", "options", "stochastic", "seeds", "part"), [
    pytest.param("boltzmann", {"beta": 0.2}, False, range(6), slice(None), id="boltzmann"),
    pytest.param("randomized", RANDOM, False, range(5), 1, id="randomized-peak-fatigue"),
    pytest.param("adaptive", {"adaptability": 0.5}, True, range(6), 4, id="adaptive-order"),
])
def test_a_model_that_draws_varies_with_the_seed(name, options, stochastic, seeds, part):
    runs = {seed: robot_assist_episode(name, options, seed, stochastic) for seed in seeds}
    assert all(robot_assist_episode(name, options, seed, stochastic) == run
               for seed, run in runs.items())
    assert len({run[part] for run in runs.values()}) > 1  # the draws do change the episode


def test_a_randomized_adaptive_human_repeats_its_episode_under_a_seed():
    options = {"inner": "adaptive", "adaptability": "uniform(0.3,1.0)"}
    assert robot_assist_episode("randomized", options, 3, stochastic=True) == \
        robot_assist_episode("randomized", options, 3, stochastic=True)


@pytest.mark.parametrize("name", MODELS)
def test_every_model_refuses_an_unknown_option_naming_it(name):
    with pytest.raises(ConfigurationError,
                       match=rf"^human model '{name}': unknown option 'no_such_option' \(known: "):
        make_human(name, AIRPLANE, no_such_option=1)


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("bad", ["fast", -1.0, math.nan, math.inf, True, None],
                         ids=["text", "negative", "nan", "inf", "bool", "none"])
def test_every_model_refuses_a_bad_number_naming_the_option(name, bad):
    human = make_human(name, AIRPLANE)
    owner = getattr(human, "inner_model", type(human)).name  # a randomized human's inner one
    keys = numeric_options(name)
    for key in keys:
        with pytest.raises(ConfigurationError, match=rf"^human model '{owner}': option '{key}' "
                                                     r"must be a finite number >= 0, got "):
            make_human(name, AIRPLANE, **{key: bad})
    assert keys or not human.options  # every model with options has a number among them


def test_the_randomized_human_names_a_bad_inner_model_option():
    with pytest.raises(ConfigurationError, match="'inner' must be the name of a human model"):
        make_human("randomized", AIRPLANE, inner=-1.0)
    with pytest.raises(ConfigurationError, match="a human model is a registered name"):
        make_human(3, AIRPLANE)


@pytest.mark.parametrize(("name", "options", "message"), [
    ("fatigued", {"fatigue_limit": 2.0}, "'fatigue_limit' is a fatigue level"),
    ("adaptive", {"adaptability": 1.5}, "human model 'adaptive': .*'adaptability' is a "
                                        r"probability in \[0, 1\]"),
    ("adaptive", {"fatigue_limit": 2.0}, "human model 'adaptive': .*'fatigue_limit' is a "
                                         "fatigue level"),
    ("randomized", {"fatigue_rate": "uniform(0.04, 0.01)"}, "LOW <= HIGH"),
    ("randomized", {"fatigue_rate": "uniform(0.01)"}, "LOW <= HIGH"),
    ("randomized", {"fatigue_rate": "choice(a, b)"}, "takes numbers"),
    ("randomized", {"fatigue_limit": "choice(0.5, 2.0)"}, "'fatigue_limit' is a fatigue level"),
    ("randomized", {"fatigue_rate": "uniform(-0.1, 0.1)"}, "must be a finite number >= 0"),
    ("randomized", {"fatigue_rate": {"low": 0.1}}, "a uniform distribution is"),
    ("randomized", {"inner": "randomized"}, "cannot be randomized itself"),
    ("randomized", {"inner": "nobody"}, "unknown human model 'nobody'"),
    ("randomized", {"inner": "adaptive", "adaptability": "uniform(0.5,1.5)"},
     "'adaptability' is a probability"),
])
def test_an_option_out_of_its_range_is_refused_naming_it(name, options, message):
    with pytest.raises(ConfigurationError, match=message):
        make_human(name, AIRPLANE, **options)


# ---------------------------------------------------------------- where options come from
def test_model_options_from_problem_file_and_arguments():
    problem = AIRPLANE.replace(human={"model": "fatigued", "fatigue_limit": 0.9})
    human = make_human(None, problem, slowdown=0.0)
    assert isinstance(human, FatiguedHuman)
    assert human.options["fatigue_limit"] == 0.9 and human.options["slowdown"] == 0.0
    assert isinstance(make_human(None, AIRPLANE.without_team_data()), PreferenceHuman)
    # The file's parameters belong to the model it names, not to one chosen instead.
    assert make_human("preference", problem).options == {}
    with pytest.raises(ConfigurationError, match="unknown option 'fatigue_rate'"):
        make_human("preference", AIRPLANE, fatigue_rate=0.1)


def test_presets_are_registered_and_take_their_file_table():
    assert [get_human_model(p.name) for p in FATIGUE_PRESETS] == list(FATIGUE_PRESETS)
    problem = AIRPLANE.replace(human={"model": "fatigued-fast", "recovery_rate": 0.2})
    human = make_human(None, problem)
    assert (human.options["fatigue_rate"], human.options["recovery_rate"]) == (0.04, 0.2)
    assert FatiguedHuman.defaults["fatigue_rate"] == 0.02  # the default model is unchanged


def test_the_adaptive_human_is_registered_with_the_fatigued_defaults():
    assert get_human_model("adaptive") is AdaptiveHuman
    human = make_human("adaptive", AIRPLANE)
    assert isinstance(human, FatiguedHuman)
    assert human.adaptability == 0.7
    assert {k: v for k, v in human.options.items() if k != "adaptability"} == \
        FatiguedHuman(AIRPLANE).options
    problem = AIRPLANE.replace(human={"model": "adaptive", "adaptability": 0.2,
                                      "fatigue_rate": 0.04})
    human = make_human(None, problem)
    assert (human.adaptability, human.options["fatigue_rate"]) == (0.2, 0.04)
    assert make_human("adaptive", AIRPLANE, adaptability=1).adaptability == 1.0


def test_randomized_python_forms_and_problem_file_table():
    human = make_human("randomized", AIRPLANE, inner="boltzmann",
                       beta={"low": 0.5, "high": 2.0}, rule_penalty=[10.0, 50.0])
    assert isinstance(human.inner, BoltzmannHuman)
    human.reset(np.random.default_rng(0))
    assert 0.5 <= human.drawn["beta"] <= 2.0 and human.drawn["rule_penalty"] in (10.0, 50.0)
    problem = AIRPLANE.replace(human={"model": "randomized", "inner": "fatigued-fast",
                                      "recovery_rate": "uniform(0.02, 0.08)"})
    human = make_human(None, problem)
    assert human.inner_model is get_human_model("fatigued-fast")
    human.reset(np.random.default_rng(0))
    assert human.inner.options["fatigue_rate"] == 0.04
    assert 0.02 <= human.inner.options["recovery_rate"] <= 0.08
    adaptive = make_human("randomized", AIRPLANE, inner="adaptive",
                          adaptability="uniform(0.3,1.0)")
    assert isinstance(adaptive, RandomizedHuman) and adaptive.inner_model is AdaptiveHuman


def test_a_problem_file_cannot_name_a_module_as_inner_model():
    problem = AIRPLANE.replace(human={"model": "randomized", "inner": "os:System"})
    with pytest.raises(ConfigurationError, match="not a module:Class"):
        make_human(None, problem)


# ---------------------------------------------------------------- the registry and plug-ins
PLUGIN = textwrap.dedent('''
    from hrc_asp.humans import HumanModel, quickest_wanted_task

    class SlowHuman(HumanModel):
        """Twice as slow as nominal; everything it builds is wanted."""
        name = "slow"
        defaults = {"factor": 2.0}

        def duration(self, action, nominal):
            return nominal * self.options["factor"]

        def judge(self, assembly):
            return False

        def choose(self, decision):
            return quickest_wanted_task(self.problem, decision)

    NotAModel = object
''')


@pytest.fixture
def plugin_path(tmp_path, monkeypatch):
    (tmp_path / "outside_humans.py").write_text(PLUGIN)
    dist = tmp_path / "outside_humans-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: outside-humans\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\n"
                                           "slow-operator = outside_humans:SlowHuman\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    sys.modules.pop("outside_humans", None)


def _run_episode(human_model, **options):
    env = hrc_assembly_v0.parallel_env(human_model=human_model, human_options=options,
                                       invalid_action="raise")
    observations, _ = env.reset(seed=0)
    while env.agents:
        actions = {a: int(np.flatnonzero(observations[a]["action_mask"])[0]) for a in env.agents}
        observations, _, _, _, infos = env.step(actions)
    return infos["human"]


def test_outside_model_by_module_and_class(plugin_path):
    model = get_human_model("outside_humans:SlowHuman")
    assert model.__name__ == "SlowHuman"
    slow, normal = _run_episode("outside_humans:SlowHuman"), _run_episode("preference")
    assert slow["makespan"] > normal["makespan"] and not slow["unwanted"]
    assert _run_episode("outside_humans:SlowHuman", factor=1.0)["makespan"] == normal["makespan"]


def test_outside_model_by_installed_entry_point(plugin_path):
    assert "slow-operator" in human_model_names()
    assert get_human_model("slow-operator").__name__ == "SlowHuman"
    assert not _run_episode("slow-operator")["unwanted"]


def test_looking_up_a_class_does_not_register_it():
    class Tired(FatiguedHuman):
        pass

    assert get_human_model(Tired) is Tired
    assert get_human_model("fatigued") is FatiguedHuman


def test_abstract_or_odd_models_are_clear_errors():
    with pytest.raises(ConfigurationError, match="cannot be built"):
        make_human("hrc_asp.humans:HumanModel", AIRPLANE)


def test_registering_a_model_in_code():
    class Tireless(PreferenceHuman):
        name = "tireless-test"

    register_human_model("tireless-test", Tireless)
    assert get_human_model("tireless-test") is Tireless
    for not_a_model in (object, dict):
        with pytest.raises(PluginError, match="must subclass"):
            register_human_model("not-a-model", not_a_model)


@pytest.mark.parametrize(("spec", "message"), [
    ("nobody", "unknown human model 'nobody'"),
    ("no_such_module_xyz:Human", "cannot import 'no_such_module_xyz'"),
    ("hrc_asp.humans:Nope", "has no 'Nope'"),
    ("hrc_asp.humans:Decision", "is not a HumanModel subclass"),
])
def test_bad_model_names_say_what_is_wrong(spec, message):
    with pytest.raises(ConfigurationError, match=message):
        get_human_model(spec)


class _Picky(PreferenceHuman):
    """A plug-in whose constructor refuses a parameter in its own way (a plain ValueError)."""

    defaults: ClassVar[dict[str, float]] = {"patience": 1.0}

    def __init__(self, problem, **options):
        super().__init__(problem, **options)
        if self.options["patience"] <= 0:
            raise ValueError("patience must be positive")


def test_a_plugin_refusing_its_options_is_a_library_error(capsys):
    from hrc_asp.cli import main

    with pytest.raises(ConfigurationError, match="patience must be positive"):
        make_human(_Picky, AIRPLANE, patience=-1.0)
    assert make_human(_Picky, AIRPLANE).options["patience"] == 1.0
    code = main(["play", "--human-model", f"{__name__}:_Picky", "--human-option",
                 "patience=-1", "--robot", "greedy"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "patience must be positive" in err and "\n" not in err
