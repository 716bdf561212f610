"""The web app's study file: conditions, counterbalanced order, seeds, and every error naming
the file and the key."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from hrc_asp.errors import ConfigurationError
from hrc_asp.web.study import default_study, latin_square, load_study

EXAMPLE = Path(__file__).resolve().parents[1] / "hrc_asp" / "data" / "studies" / "example.toml"


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "study.toml"
    path.write_text(text)
    return path


def test_the_example_study_loads_with_every_problem_beside_every_robot():
    study = load_study(EXAMPLE)
    assert study.name == "airplane-robots"
    assert [(c.problem, c.robot) for c in study.conditions] == [
        ("airplane", "greedy"), ("airplane", "model-based")]
    assert study.episodes == 2 and study.order == "counterbalanced"
    assert study.human_model == "fatigued" and study.show["fatigue"] is True
    assert len(study.sha256) == 64


def test_the_default_study_is_one_airplane_episode_beside_the_greedy_robot():
    study = default_study()
    assert [(c.problem, c.robot) for c in study.conditions] == [("airplane", "greedy")]
    plan = study.plan(0)
    assert [(e["episode"], e["problem"], e["robot"]) for e in plan] == [
        (0, "airplane", "greedy")]


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
def test_the_latin_square_is_balanced(n):
    rows = latin_square(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n) or n == 1
    for row in rows:
        assert sorted(row) == list(range(n))
    for position in range(n):  # each condition comes at each position equally often
        counts = [sum(row[position] == c for row in rows) for c in range(n)]
        assert len(set(counts)) == 1
    if n > 1:  # each condition follows each other equally often (Williams' design)
        pairs = [(row[k], row[k + 1]) for row in rows for k in range(n - 1)]
        counts = [pairs.count(p) for p in itertools.permutations(range(n), 2)]
        assert len(set(counts)) == 1


def test_counterbalanced_participants_take_the_rows_in_turn(tmp_path):
    path = write(tmp_path, 'name = "s"\nproblems = ["airplane"]\n'
                           'robots = ["greedy", "random", "model-based"]\nepisodes = 2\n')
    study = load_study(path)
    orders = [[c.robot for c in study.condition_order(p)] for p in range(7)]
    square = latin_square(3)
    names = ["greedy", "random", "model-based"]
    assert orders[:6] == [[names[c] for c in row] for row in square]
    assert orders[6] == orders[0]
    plan = study.plan(1)
    assert [e["robot"] for e in plan] == ["random", "random", "model-based", "model-based",
                                          "greedy", "greedy"]
    assert [e["episode"] for e in plan] == list(range(6))


def test_a_fixed_order_is_the_listed_one(tmp_path):
    path = write(tmp_path, 'name = "s"\norder = "fixed"\n'
                           '[[conditions]]\nproblem = "airplane"\nrobot = "random"\n'
                           '[[conditions]]\nname = "g"\nproblem = "airplane"\nrobot = "greedy"\n')
    study = load_study(path)
    for p in range(3):
        assert [c.name for c in study.condition_order(p)] == ["airplane-random", "g"]


def test_seeds_derive_from_the_study_seed_and_the_participant_number(tmp_path):
    text = 'name = "s"\nproblems = ["airplane"]\nepisodes = 3\nseed = {}\n'
    one = load_study(write(tmp_path, text.format(7)))
    assert one.episode_seeds(0) == load_study(write(tmp_path, text.format(7))).episode_seeds(0)
    seeds = {one.episode_seeds(p) for p in range(5)}
    assert len(seeds) == 5  # each participant its own
    assert load_study(write(tmp_path, text.format(8))).episode_seeds(0) != one.episode_seeds(0)
    assert len(set(one.episode_seeds(0))) == 3


@pytest.mark.parametrize(("text", "key"), [
    ('problems = ["airplane"]', "name"),
    ('name = "a b"\nproblems = ["airplane"]', "name"),
    ('name = "s"', "problems"),
    ('name = "s"\nproblems = ["no-such-problem"]', "problems[0]"),
    ('name = "s"\nproblems = ["airplane"]\nrobots = ["nobody"]', "robots[0]"),
    ('name = "s"\nproblems = ["airplane"]\norder = "random"', "order"),
    ('name = "s"\nproblems = ["airplane"]\nepisodes = 0', "episodes"),
    ('name = "s"\nproblems = ["airplane"]\nepisodes = "2"', "episodes"),
    ('name = "s"\nproblems = ["airplane"]\nseed = -1', "seed"),
    ('name = "s"\nproblems = ["airplane"]\nhuman_model = "nobody"', "human_model"),
    ('name = "s"\nproblems = ["airplane"]\nhuman_model = "fatigued"\n'
     '[human_options]\nno_such_option = 1', "human_options"),
    ('name = "s"\nproblems = ["airplane"]\n[rules]\nconflict_rule = "x"', "rules"),
    ('name = "s"\nproblems = ["airplane"]\n[show]\nclock = true', "show.clock"),
    ('name = "s"\nproblems = ["airplane"]\n[show]\nfatigue = 1', "show.fatigue"),
    ('name = "s"\nproblems = ["airplane"]\ncolour = "red"', "colour"),
    ('name = "s"\nproblems = ["airplane"]\nconsent = " "', "consent"),
    ('name = "s"\n[[conditions]]\nproblem = "airplane"', "conditions[0].robot"),
    ('name = "s"\n[[conditions]]\nproblem = "airplane"\nrobot = "greedy"\nspeed = 2',
     "conditions[0].speed"),
    ('name = "s"\n[[conditions]]\nname = "x"\nproblem = "airplane"\nrobot = "greedy"\n'
     '[[conditions]]\nname = "x"\nproblem = "airplane"\nrobot = "random"', "conditions[1].name"),
    ('name = "s"\nproblems = ["airplane"]\n[[conditions]]\nproblem = "airplane"\n'
     'robot = "greedy"', "conditions"),
])
def test_a_study_error_names_the_file_and_the_key(tmp_path, text, key):
    path = write(tmp_path, text)
    with pytest.raises(ConfigurationError) as caught:
        load_study(path)
    assert str(caught.value).startswith(f"{path}: {key}: "), str(caught.value)


def test_a_file_that_is_not_toml_is_named(tmp_path):
    path = write(tmp_path, "name = ")
    with pytest.raises(ConfigurationError, match=f"^{path}: not a TOML file"):
        load_study(path)
    with pytest.raises(ConfigurationError, match="cannot read the study"):
        load_study(tmp_path / "missing.toml")


def test_a_policy_folder_and_a_problem_file_are_relative_to_the_study(tmp_path):
    (tmp_path / "robot").mkdir()
    problem = tmp_path / "p.toml"
    problem.write_text((Path(__file__).resolve().parents[1] / "hrc_asp" / "data"
                        / "airplane.toml").read_text())
    study = load_study(write(tmp_path, 'name = "s"\nproblems = ["p.toml"]\n'
                                       'robots = ["robot"]'))
    (condition,) = study.conditions
    assert condition.problem == str(problem.resolve())
    assert condition.robot == str((tmp_path / "robot").resolve())


def test_a_study_may_not_name_a_module_to_import(tmp_path, monkeypatch):
    # A study file is data: "module:Class" would run the module; it is refused unimported.
    (tmp_path / "trap.py").write_text("import pathlib\npathlib.Path('imported').touch()\n"
                                      "class Human: pass\n")
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, 'name = "s"\nproblems = ["airplane"]\nhuman_model = "trap:Human"')
    with pytest.raises(ConfigurationError, match=f"^{path}: human_model: 'trap:Human' names a "
                                                 "module"):
        load_study(path)
    assert not (tmp_path / "imported").exists()


def test_a_fitted_body_model_is_read_relative_to_the_study(tmp_path, monkeypatch):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "human.toml").write_text("[model]\nbeta = 2.0\nfatigue_rate = 0.03\n")
    path = write(folder, 'name = "s"\nproblems = ["airplane"]\n'
                         'human_model = "fitted:human.toml"')
    monkeypatch.chdir(tmp_path)  # not the study's folder
    study = load_study(path)
    assert study.human_model == f"fitted:{(folder / 'human.toml').resolve()}"
