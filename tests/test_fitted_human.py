"""Choice probabilities of the human models, the fitted human's equations, and fitted files
(``fitted:PATH``) wherever a human model is taken."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from problems import AIRPLANE

from hrc_asp.cli import build_parser, main
from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.cross_play import HumanSpec
from hrc_asp.humans import make_human
from hrc_asp.humans.base import Decision, HumanModel
from hrc_asp.humans.builtin import FatiguedHuman
from hrc_asp.humans.fitted import FittedHuman
from hrc_asp.humans.registry import check_model_spec, file_human, get_human_model
from hrc_asp.mdp.agents import HUMAN, ROBOT
from hrc_asp.mdp.team import TeamAssembly
from hrc_asp.problem.io import load_problem, problem_to_toml

#: Every built-in model, with options that make its choice less one-sided where it draws.
MODELS = {
    "preference": {}, "fatigued": {}, "fatigued-fast": {}, "fatigued-slow": {},
    "fatigued-slow-recovery": {}, "fatigued-fast-recovery": {},
    "boltzmann": {"beta": 0.4}, "boltzmann-fatigued": {"beta": 0.4, "fatigue_rate": 0.05},
    "adaptive": {"adaptability": 0.6, "fatigue_rate": 0.05},
    "randomized": {"inner": "boltzmann-fatigued", "beta": "uniform(0.2, 0.8)"},
    "fitted": {"beta": 0.4, "fatigue_rate": 0.05, "rest_sharpness": 8.0},
}
DRAWS = 300


def _set_rng(human: HumanModel, rng: np.random.Generator) -> None:
    human.rng = rng
    if hasattr(human, "inner"):  # randomized: the inner model draws
        human.inner.rng = rng


@settings(max_examples=40, deadline=None)
@given(name=st.sampled_from(sorted(MODELS)), seed=st.integers(0, 2**16))
def test_choice_probabilities_are_what_choose_draws(name, seed):
    # Random team episodes (a random robot, whose move the human sees): at every decision the
    # probabilities sum to 1, are 0 on invalid actions, and DRAWS calls of choose with fresh
    # generators take only actions of positive probability, as often as the probabilities say.
    human = make_human(name, AIRPLANE, **MODELS[name])
    team = TeamAssembly(AIRPLANE, human)
    team.reset(np.random.default_rng(seed))
    robot_rng = np.random.default_rng(seed + 1)
    while not team.finished:
        robot = int(robot_rng.choice(np.flatnonzero(team.action_mask(ROBOT))))
        action = team.wait
        if HUMAN not in team.running and team.task_mask(HUMAN):
            decision = team.decision(robot_plan=robot)
            p = human.choice_probabilities(decision)
            assert p.shape == (AIRPLANE.n_tasks + 1,)
            assert math.isclose(p.sum(), 1.0, abs_tol=1e-12)
            assert (p[~decision.action_mask] == 0).all() and (p >= 0).all()
            kept = human.rng
            counts = np.zeros(len(p))
            for k in range(DRAWS):
                _set_rng(human, np.random.default_rng([seed, k]))
                counts[human.choose(decision)] += 1
            _set_rng(human, kept)
            assert (p[counts > 0] > 0).all()
            spread = 4.5 * np.sqrt(p * (1 - p) / DRAWS) + 1e-9
            assert (np.abs(counts / DRAWS - p) <= spread).all(), (counts / DRAWS, p)
            if name.startswith(("preference", "fatigued")):  # deterministic: one-hot
                assert p.max() == 1.0 and counts[p.argmax()] == DRAWS
            action = human.choose(decision)
        team.step({HUMAN: action, ROBOT: robot})


def test_the_adaptive_human_mixes_its_choice_and_the_alternative():
    # At the start nothing is done: task 1 is the only open task of the airplane but for 7,
    # 8 (robot_plan = the human's own choice, alpha 0.6).
    human = make_human("adaptive", AIRPLANE, adaptability=0.6)
    team = TeamAssembly(AIRPLANE, human)
    team.reset(np.random.default_rng(0))
    own = FatiguedHuman.choose(human, team.decision())
    p = human.choice_probabilities(team.decision(robot_plan=own))
    assert p[own] == pytest.approx(0.4) and p.sum() == pytest.approx(1.0)
    assert sorted(np.round(p[p > 0], 12)) == [0.4, 0.6]


def test_a_subclass_with_its_own_choose_says_nothing_unless_it_says_its_probabilities():
    class Contrary(FatiguedHuman):
        name = "contrary"

        def choose(self, decision: Decision) -> int:
            return int(np.flatnonzero(decision.action_mask)[-1])

    human = Contrary(AIRPLANE)
    team = TeamAssembly(AIRPLANE, human)
    team.reset(np.random.default_rng(0))
    assert human.choice_probabilities(team.decision()) is None


# ------------------------------------------------------------------ the fitted human's equations
def test_the_fitted_human_works_slower_when_tired_and_quicker_with_speed():
    human = FittedHuman(AIRPLANE, fatigue_rate=0.1, slowdown=0.5, speed=2.0)
    human.reset(np.random.default_rng(0))
    load = AIRPLANE.ergonomic_loads[0]  # 0.5
    human.work(0, math.log(1 / 0.7) / (0.1 * load))  # fatigue 1 - exp(-lambda load t) = 0.3
    assert human.fatigue == pytest.approx(0.3, abs=1e-12)
    assert human.duration(1, 10.0) == pytest.approx(10.0 * (1 + 0.5 * 0.3) / 2.0)
    assert human.fatigue_after_task(0, 10.0, 0.3) == pytest.approx(
        1 - 0.7 * math.exp(-0.1 * load * 10.0 * 1.15 / 2.0))
    human.rest(10.0)  # recovery_rate 0.05
    assert human.fatigue == pytest.approx(0.3 * math.exp(-0.5))


def _decision(tasks, durations, *, wait, robot_busy, started=()):
    mask = np.zeros(AIRPLANE.n_tasks + 1, dtype=bool)
    mask[list(tasks)] = True
    mask[-1] = wait
    times = [math.inf] * AIRPLANE.n_tasks
    for a, t in zip(tasks, durations, strict=True):
        times[a] = t
    return Decision(mask, tuple(times), 0, tuple(started), robot_busy, 0.0)


def test_the_fitted_human_rests_by_a_logistic_and_draws_its_task_by_boltzmann():
    human = FittedHuman(AIRPLANE, fatigue_rate=0.1, beta=0.5, rest_threshold=0.25,
                        rest_sharpness=10.0)
    human.reset(np.random.default_rng(0))
    human.work(0, math.log(1 / 0.7) / (0.1 * 0.5))  # fatigue 0.3
    rest = 1 / (1 + math.exp(-10.0 * (0.3 - 0.25)))
    p = human.choice_probabilities(_decision((1, 2), (5.0, 7.0), wait=True, robot_busy=True))
    first = 1 / (1 + math.exp(-0.5 * 2.0))
    assert p[-1] == pytest.approx(rest)
    assert p[1] == pytest.approx((1 - rest) * first) and p[2] == pytest.approx(
        (1 - rest) * (1 - first))
    # The robot idle: no rest; no task valid: WAIT.
    p = human.choice_probabilities(_decision((1, 2), (5.0, 7.0), wait=True, robot_busy=False))
    assert p[-1] == 0 and p[1] == pytest.approx(first)
    assert human.choice_probabilities(_decision((), (), wait=True, robot_busy=True))[-1] == 1


def test_the_fitted_human_pays_the_rule_penalty_for_a_task_that_breaks_a_rule():
    # The airplane: task 8 directly after task 7 is unwanted.
    seven, eight, one = (AIRPLANE.index_of[t] for t in (7, 8, 1))
    human = FittedHuman(AIRPLANE, beta=0.5, rule_penalty=3.0)
    human.reset(np.random.default_rng(0))
    p = human.choice_probabilities(_decision((one, eight), (6.0, 6.0), wait=False,
                                             robot_busy=False, started=(seven,)))
    assert p[eight] == pytest.approx(1 / (1 + math.exp(0.5 * 3.0)))


def test_the_fitted_human_draws_once_by_the_cumulative_probabilities():
    human = FittedHuman(AIRPLANE, beta=0.5)
    decision = _decision((1, 2), (5.0, 7.0), wait=False, robot_busy=False)
    p = FittedHuman(AIRPLANE, beta=0.5).choice_probabilities(decision)
    for seed in range(20):
        human.reset(np.random.default_rng(seed))
        u = np.random.default_rng(seed).random()
        assert human.choose(decision) == (1 if u < p[1] else 2)


# ------------------------------------------------------------------ fitted files
FITTED_TOML = """\
[model]
fatigue_rate = 0.03
recovery_rate = 0.06
slowdown = 0.4
speed = 1.25
beta = 0.7
rest_threshold = 0.35

[fit]
format = "hrc-asp-fitted-human"
version = 1
episodes = 40
"""


@pytest.fixture
def fitted_file(tmp_path):
    path = tmp_path / "human.toml"
    path.write_text(FITTED_TOML)
    return path


def test_a_fitted_file_loads_with_its_parameters_as_defaults(fitted_file):
    spec = f"fitted:{fitted_file}"
    assert check_model_spec(spec) == spec
    model = get_human_model(spec)
    assert issubclass(model, FittedHuman) and model is get_human_model(spec)
    human = make_human(spec, AIRPLANE)
    assert human.options["speed"] == 1.25 and human.options["beta"] == 0.7
    assert human.options["rule_penalty"] == FittedHuman.defaults["rule_penalty"]
    assert make_human(spec, AIRPLANE, beta=0.2).options["beta"] == 0.2
    fitted_file.write_text(FITTED_TOML.replace("beta = 0.7", "beta = 0.9"))
    assert make_human(spec, AIRPLANE).options["beta"] == 0.9  # the file's text now


def test_a_fitted_file_is_a_cross_play_human_with_overrides(fitted_file):
    spec = HumanSpec.parse(f"fitted:{fitted_file}")
    assert spec.model == f"fitted:{fitted_file}" and spec.options == ()
    spec.check(AIRPLANE)
    tuned = HumanSpec.parse(f"fitted:{fitted_file}:beta=0.2,speed=1")
    assert tuned.model == f"fitted:{fitted_file}"
    assert tuned.kwargs == {"beta": 0.2, "speed": 1}
    assert HumanSpec.parse(tuned.label) == tuned
    assert HumanSpec.parse(f"fitted:{fitted_file},beta=0.2,speed=1") == tuned
    assert make_human(tuned.model, AIRPLANE, **tuned.kwargs).options["beta"] == 0.2


def test_solve_team_takes_a_fitted_human(fitted_file, capsys):
    code = main(["solve", "airplane", "--team", "--human-model", f"fitted:{fitted_file}",
                 "--json"])
    out = capsys.readouterr().out
    assert code == 0 and f"fitted:{fitted_file}" in out and '"makespan"' in out


@pytest.mark.parametrize(("text", "message"), [
    (None, r"no such file"),
    ("[model\n", r"human\.toml: not a TOML file"),
    ("[fit]\nformat = 'hrc-asp-fitted-human'\n", r"human\.toml: no \[model\] table"),
    ("[model]\nbeta = 0.5\nbogus = 1\n", r"human\.toml: \[model\] bogus: unknown parameter"),
    ("[model]\nbeta = 'high'\n", r"human\.toml: \[model\] beta must be a finite number >= 0"),
    ("[model]\nbeta = -1\n", r"human\.toml: \[model\] beta must be"),
    ("[model]\nrest_threshold = 2\n", r"human\.toml: \[model\] rest_threshold must be"),
    ("[model]\nspeed = 0\n", r"human\.toml: \[model\] speed must be positive"),
    ("[model]\n[fit]\nformat = 'other'\n", r"human\.toml: \[fit\] format"),
    ("[model]\n[fit]\nversion = 2\n", r"human\.toml: \[fit\] version"),
])
def test_a_malformed_fitted_file_is_refused_naming_the_file_and_the_key(tmp_path, text, message):
    path = tmp_path / "human.toml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(ConfigurationError, match=message):
        make_human(f"fitted:{path}", AIRPLANE)


def test_an_empty_fitted_path_is_refused():
    with pytest.raises(ConfigurationError, match=r"expected fitted:PATH"):
        check_model_spec("fitted:")


def test_a_problem_file_may_not_name_a_fitted_file(fitted_file, tmp_path):
    text = problem_to_toml(AIRPLANE).replace('model = "fatigued"',
                                             f'model = "fitted:{fitted_file}"')
    assert f"fitted:{fitted_file}" in text
    path = tmp_path / "problem.toml"
    path.write_text(text)
    with pytest.raises(ConfigurationError, match=r"\[human\] model .*may not name a fitted human "
                                                 r"file .*--human-model fitted:PATH"):
        file_human(load_problem(path))


def test_train_hrc_reads_the_fitted_file_before_it_trains(fitted_file, capsys, tmp_path):
    missing = fitted_file.with_name("missing.toml")
    code = main(["train-hrc", "robot", "--human-model", f"fitted:{missing}", "--steps", "1",
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "no such file" in err and "missing.toml" in err


@pytest.mark.parametrize("argv", [["train-hrc", "robot", "--out", "o"], ["hrc-study", "--out", "o"],
                                  ["play"], ["solve", "airplane", "--team"]])
def test_the_team_commands_take_a_fitted_human_model(argv):
    # A path, not a module:Class (which "fitted:human.toml" would also read as).
    args = build_parser().parse_args([*argv, "--human-model", "fitted:study/human.toml"])
    assert args.human_model == "fitted:study/human.toml"


def test_cross_play_takes_fitted_training_and_held_out_humans():
    args = build_parser().parse_args(["cross-play", "--out", "o", "--train-human",
                                      "fitted:study/a.toml", "--heldout-human",
                                      "fitted:study/b.toml,beta=2"])
    assert args.train_human == [HumanSpec("fitted:study/a.toml")]
    assert args.heldout_human == [HumanSpec.of("fitted:study/b.toml", beta=2)]
