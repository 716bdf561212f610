"""Human models: the fatigue equations by hand, options, the plug-in registry, team data."""

from __future__ import annotations

import math
import sys
import textwrap
from typing import ClassVar

import numpy as np
import pytest
from problems import AIRPLANE

import hrc_asp
from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.errors import ProblemError
from hrc_asp.humans import (
    ENTRY_POINT_GROUP,
    FatiguedHuman,
    HumanModel,
    PreferenceHuman,
    get_human_model,
    human_model_names,
    make_human,
    register_human_model,
)
from hrc_asp.humans.fatigue import fatigue_after_rest, fatigue_after_work, slowed_duration


# ---------------------------------------------------------------- equations by hand
def test_fatigue_accumulates_exponentially_with_load():
    # F = 1 - (1 - 0.2) exp(-0.02 * 0.5 * 10) = 1 - 0.8 * 0.904837 = 0.276130
    assert fatigue_after_work(0.2, 0.5, 0.02, 10) == pytest.approx(0.276130, abs=1e-6)
    # From rest, load 1, rate 0.1, 5 t.u.: 1 - exp(-0.5) = 0.393469
    assert fatigue_after_work(0.0, 1.0, 0.1, 5) == pytest.approx(0.393469, abs=1e-6)
    assert fatigue_after_work(0.3, 0.0, 0.02, 100) == pytest.approx(0.3)  # no load: no change
    # Two halves equal the whole (the closed form composes).
    half = fatigue_after_work(fatigue_after_work(0.1, 0.6, 0.03, 4), 0.6, 0.03, 4)
    assert half == pytest.approx(fatigue_after_work(0.1, 0.6, 0.03, 8))


def test_fatigue_recovers_exponentially_and_slows_the_human():
    # F = 0.3 exp(-0.05 * 4) = 0.3 * 0.818731 = 0.245619
    assert fatigue_after_rest(0.3, 0.05, 4) == pytest.approx(0.245619, abs=1e-6)
    assert fatigue_after_rest(0.0, 0.05, 10) == 0.0
    assert slowed_duration(10.0, 0.3, 0.5) == pytest.approx(11.5)
    assert slowed_duration(10.0, 0.0, 0.5) == 10.0


def test_fatigued_human_state_and_judgement():
    human = make_human("fatigued", AIRPLANE)
    human.reset(np.random.default_rng(0))
    human.work(AIRPLANE.index_of[7], 11.0)  # load 0.7
    assert human.fatigue == pytest.approx(1 - math.exp(-0.02 * 0.7 * 11))
    assert human.duration(0, 10.0) == pytest.approx(10.0 * (1 + 0.5 * human.fatigue))
    before = human.fatigue
    human.rest(10.0)
    assert human.fatigue == pytest.approx(before * math.exp(-0.5))
    human.reset(np.random.default_rng(0))
    assert human.fatigue == 0.0


def test_model_options_from_problem_file_and_arguments():
    problem = AIRPLANE.replace(human={"model": "fatigued", "fatigue_limit": 0.9})
    human = make_human(None, problem, slowdown=0.0)
    assert isinstance(human, FatiguedHuman)
    assert human.options["fatigue_limit"] == 0.9 and human.options["slowdown"] == 0.0
    assert isinstance(make_human(None, AIRPLANE.without_team_data()), PreferenceHuman)
    with pytest.raises(ValueError, match="unknown option 'fatigue_limt'"):
        make_human("fatigued", AIRPLANE, fatigue_limt=0.5)
    with pytest.raises(ValueError, match="'fatigue_limit' is a fatigue level"):
        make_human("fatigued", AIRPLANE, fatigue_limit=2.0)
    with pytest.raises(ValueError, match="must be a finite number >= 0"):
        make_human("fatigued", AIRPLANE, recovery_rate="fast")
    with pytest.raises(ValueError, match="must be a finite number >= 0"):
        make_human("fatigued", AIRPLANE, fatigue_rate=float("inf"))
    # The file's parameters belong to the model it names, not to one chosen instead.
    assert make_human("preference", problem).options == {}
    with pytest.raises(ValueError, match="unknown option"):
        make_human("preference", AIRPLANE, fatigue_rate=0.1)


# ---------------------------------------------------------------- plug-ins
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
    with pytest.raises(ValueError, match="cannot be built"):
        make_human("hrc_asp.humans:HumanModel", AIRPLANE)


def test_registering_a_model_in_code():
    class Tireless(PreferenceHuman):
        name = "tireless-test"

    register_human_model("tireless-test", Tireless)
    assert get_human_model("tireless-test") is Tireless
    with pytest.raises(TypeError, match="must subclass"):
        register_human_model("bad", object)


@pytest.mark.parametrize(("spec", "message"), [
    ("nobody", "unknown human model 'nobody'"),
    ("no_such_module_xyz:Human", "cannot import 'no_such_module_xyz'"),
    ("hrc_asp.humans:Nope", "has no 'Nope'"),
    ("hrc_asp.humans:Decision", "is not a HumanModel subclass"),
])
def test_bad_model_names_say_what_is_wrong(spec, message):
    with pytest.raises(ValueError, match=message):
        get_human_model(spec)


def test_every_model_is_a_human_model():
    for name in ("preference", "fatigued"):
        assert issubclass(get_human_model(name), HumanModel)


# ---------------------------------------------------------------- team data in problem files
def test_team_data_round_trips_and_defaults():
    text = hrc_asp.problem_to_toml(AIRPLANE)
    again = hrc_asp.parse_problem(text)
    assert again == AIRPLANE
    assert AIRPLANE.robot_times[AIRPLANE.index_of[1]] == 15.0
    assert AIRPLANE.ergonomic_loads[AIRPLANE.index_of[7]] == 0.7
    assert AIRPLANE.robot_tool_change_time == 1.0
    # A file without team data: the robot can do everything at the human's speed.
    plain = AIRPLANE.without_team_data()
    assert plain.robot_times == plain.base_times and all(plain.robot_can_do)
    assert "[robot]" not in hrc_asp.problem_to_toml(plain)


MINIMAL = """
[problem]
name = "p"
tool_change_time = 1.0
[[tasks]]
id = 1
base_time = 2.0
tool = 1
{task}
[[tasks]]
id = 2
base_time = 3.0
tool = 1
{extra}
"""


@pytest.mark.parametrize(("task", "extra", "message"), [
    ("robot_time = -1.0", "", r"tasks\[0\] \(id 1\).robot_time: must be > 0"),
    ("ergonomic_load = 1.5", "", r"ergonomic_load: must be between 0 and 1"),
    ("ergonomic_load = -0.1", "", r"ergonomic_load: must be >= 0"),
    ("ergonomic_load = 'high'", "", r"ergonomic_load: must be a number"),
    ("", "[robot]\nspeed_factor = 0", r"robot.speed_factor: must be > 0"),
    ("", "[robot]\ncannot_do = [3]", r"robot.cannot_do: refers to unknown task id 3"),
    ("", "[robot]\ncannot_do = [1, 1]", r"robot.cannot_do: lists task 1 twice"),
    ("", "[robot]\ncannot_do = 1", r"robot.cannot_do: must be a list"),
    ("", "[robot]\ntool_change_time = -2", r"robot.tool_change_time: must be >= 0"),
    ("", "[robot]\nspeed = 2", r"robot: unknown key 'speed'"),
    ("", "[human]\nmodel = 'fatigued'\n[human.extra]\nx = 1", r"human.extra: must be a string"),
])
def test_malformed_team_data_is_rejected_with_its_place(task, extra, message):
    with pytest.raises(ProblemError, match=message):
        hrc_asp.parse_problem(MINIMAL.format(task=task, extra=extra), "p.toml")


def test_team_tables_must_be_tables():
    for key in ("robot", "human"):
        text = f"{key} = 3\n" + MINIMAL.format(task="", extra="")
        with pytest.raises(ProblemError, match=f"{key}: must be a table"):
            hrc_asp.parse_problem(text, "p.toml")


class _Picky(PreferenceHuman):
    """A plug-in whose constructor refuses a parameter in its own way (a plain ValueError)."""

    defaults: ClassVar[dict[str, float]] = {"patience": 1.0}

    def __init__(self, problem, **options):
        super().__init__(problem, **options)
        if self.options["patience"] <= 0:
            raise ValueError("patience must be positive")


def test_a_plugin_refusing_its_options_is_a_library_error(capsys):
    from hrc_asp.cli import main
    from hrc_asp.errors import ConfigurationError

    airplane = hrc_asp.load_problem("airplane")
    with pytest.raises(ConfigurationError, match="patience must be positive"):
        make_human(_Picky, airplane, patience=-1.0)
    assert make_human(_Picky, airplane).options["patience"] == 1.0
    code = main(["play", "--human-model", f"{__name__}:_Picky", "--human-option",
                 "patience=-1", "--robot", "greedy"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "patience must be positive" in err and "\n" not in err
