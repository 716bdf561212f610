"""HRC data for products: the seeded derivation, ``NAME+hrc``, overlays of measured data,
``generate --hrc``, ``export``, and the team commands on such problems."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest

from hrc_asp.cli import main
from hrc_asp.envs.hrc_assembly_v0 import parallel_env
from hrc_asp.errors import ProblemError
from hrc_asp.humans import make_human
from hrc_asp.policies.team.baselines import GreedyRobotPolicy
from hrc_asp.policies.team.evaluate import play_team_episode
from hrc_asp.problem.generator import SetupSpec, generate
from hrc_asp.problem.hrc_data import FATIGUE_WORK, derive_hrc, time_quantiles
from hrc_asp.problem.io import load_problem, problem_to_toml
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.product import generate_product
from hrc_asp.problem.suite import DATA_ENV

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get(DATA_ENV, ROOT.parent / "shared" / "data"))


@pytest.fixture(autouse=True)
def data_env(monkeypatch: pytest.MonkeyPatch) -> None:
    if not DATA.is_dir():
        pytest.fail(f"{DATA} is missing: the published data folder must be at ../shared/data "
                    f"or named by {DATA_ENV}")
    monkeypatch.setenv(DATA_ENV, str(DATA))


def derived(problem: AssemblyProblem) -> AssemblyProblem:
    return derive_hrc(problem, problem.name + "+hrc")


SOURCES = {"product-20": lambda: generate_product(20, 0),
           "product-40": lambda: generate_product(40, 3), "random-20": lambda: generate(20, 1),
           "gunther": lambda: load_problem("salbp/gunther"),
           "setups": lambda: generate_product(16, 2, setups=(SetupSpec("direction", 4),))}


def test_the_derivation_is_the_same_for_a_key_and_differs_across_keys() -> None:
    source = generate_product(20, 0)
    assert derive_hrc(source, "a") == derive_hrc(source, "a")
    a, b = derive_hrc(source, "a"), derive_hrc(source, "b")
    assert a.ergonomic_loads != b.ergonomic_loads
    assert a.robot_times != b.robot_times
    assert a.robot.cannot_do != b.robot.cannot_do


@pytest.mark.parametrize("name", list(SOURCES))
def test_derived_data_keeps_the_product_and_gives_the_robot_and_the_loads(name: str) -> None:
    source = SOURCES[name]()
    team = derived(source)
    n = source.n_tasks
    # Everything of the single-agent problem is the source's (its description says more).
    assert team.without_team_data().replace(description=source.description) == \
        source.without_team_data()
    assert team.task_ids == source.task_ids and team.description.startswith(source.description)
    # Loads in [0, 1], their load * time summing to the airplane's 33 t.u. (none capped here).
    loads = team.ergonomic_loads
    assert all(0 < load <= 1 for load in loads)
    assert sum(load * t for load, t in zip(loads, team.base_times, strict=True)) == \
        pytest.approx(FATIGUE_WORK, rel=1e-3)
    # round(0.2 n) tasks the robot cannot do, which keep no robot time; the others 1.2 to
    # 1.875 times the human's time (rounded to 0.1), so the robot has most of the tasks.
    assert len(team.robot.cannot_do) == round(0.2 * n) and sum(team.robot_can_do) >= 0.8 * n - 1
    for task, can in zip(team.tasks, team.robot_can_do, strict=True):
        if can:
            assert 1.2 * task.base_time - 0.05 <= task.robot_time <= 1.875 * task.base_time + 0.05
        else:
            assert task.robot_time is None
    tool_matrix = any(spec.is_tool for spec in source.setups)
    assert team.robot.tool_change_time == (None if tool_matrix else source.tool_change_time / 2)
    assert team.human_options == {"model": "fatigued"}


def test_loads_are_heavier_for_longer_tasks_of_a_group_and_quantiles_by_hand() -> None:
    assert time_quantiles([5.0, 1.0, 3.0, 3.0]) == [1.0, 0.0, 0.5, 0.5]
    assert time_quantiles([2.0, 2.0]) == [0.5, 0.5]
    team = derived(load_problem("salbp/kilbrid"))
    loads, times = team.ergonomic_loads, team.base_times
    longest = max(range(team.n_tasks), key=lambda a: times[a])
    shortest = min(range(team.n_tasks), key=lambda a: times[a])
    # 0.75 * 0.85 * 0.3 against 1.25 * 1.15 * 0.7 at most: ratio 0.24 to 4.7 either way; the
    # mean over the longest third is above the shortest third's.
    by_time = sorted(range(team.n_tasks), key=lambda a: times[a])
    third = team.n_tasks // 3
    assert sum(loads[a] for a in by_time[-third:]) > sum(loads[a] for a in by_time[:third])
    assert loads[longest] != loads[shortest]


def test_a_problem_with_hrc_data_is_refused() -> None:
    with pytest.raises(ProblemError, match=r"^airplane.toml: carries HRC data already "
                                           r"\(tasks.ergonomic_load, \[robot\]\)"):
        load_problem("airplane+hrc")
    team = derived(generate(8, 0))
    with pytest.raises(ProblemError, match="carries HRC data already"):
        derived(team)
    with pytest.raises(ProblemError, match="mishra-deb/motor-drive: every task takes no time"):
        load_problem("mishra-deb/motor-drive+hrc")


def test_hrc_names_load_for_entries_files_and_built_ins(tmp_path: Path) -> None:
    team = load_problem("salbp/mertens+hrc")
    assert team.name == "salbp/mertens+hrc" and team.source == "salbp/mertens+hrc"
    assert team == derive_hrc(load_problem("salbp/mertens"), "salbp/mertens+hrc").replace(
        name="salbp/mertens+hrc")
    assert sum(team.robot_can_do) == 6 and team.ergonomic_loads != (0.0,) * 7
    source = generate(12, 4)
    path = tmp_path / "twelve.toml"
    path.write_text(problem_to_toml(source))
    from_file = load_problem(f"{path}+hrc")  # keyed by the problem's name, not its path
    assert from_file == derive_hrc(source, "random-12-4+hrc").replace(name="random-12-4+hrc")
    with pytest.raises(ProblemError, match="salbp/nosuch: no such suite entry"):
        load_problem("salbp/nosuch+hrc")
    with pytest.raises(ProblemError, match=r"missing\.toml: no such file"):
        load_problem(f"{tmp_path / 'missing.toml'}+hrc")


def test_generate_hrc_and_export_write_the_derived_data(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "p.toml"
    assert main(["generate", "--tasks", "12", "--structure", "product", "--hrc",
                 "--out", str(out)]) == 0
    assert load_problem(out) == derived(generate_product(12, 0))
    exported = tmp_path / "mertens.toml"
    assert main(["export", "salbp/mertens+hrc", "-o", str(exported)]) == 0
    assert capsys.readouterr().out == f"salbp/mertens+hrc: 7 tasks -> {exported}\n"
    assert load_problem(exported) == load_problem("salbp/mertens+hrc")
    assert "robot_time" in exported.read_text()
    assert main(["export", "salbp/mertens+hrc", "-o", str(exported)]) == 2
    assert "exists already; give --force" in capsys.readouterr().err


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_an_overlay_replaces_what_was_measured(tmp_path: Path) -> None:
    path = write(tmp_path / "lab.toml", """
base = "salbp/mertens+hrc"
description = "measured in our cell"
[robot]
tool_change_time = 0.5
[[tasks]]
id = 2
robot_time = 9.5
ergonomic_load = 0.25
[[tasks]]
id = 3
robot = false
""")
    lab, team = load_problem(path), load_problem("salbp/mertens+hrc")
    assert lab.source == str(path) and lab.description.endswith(" measured in our cell")
    assert lab.robot.tool_change_time == 0.5 and lab.robot.speed_factor == team.robot.speed_factor
    index = lab.index_of
    assert lab.tasks[index[2]].robot_time == 9.5 and lab.tasks[index[2]].ergonomic_load == 0.25
    assert 3 in lab.robot.cannot_do and set(team.robot.cannot_do) < set(lab.robot.cannot_do)
    for tid in (1, 4, 5, 6, 7):  # the rows not given keep the derived numbers
        assert lab.tasks[index[tid]] == team.tasks[index[tid]]
    # On the bare product, with a relative path: only what is given.
    write(tmp_path / "seven.toml", problem_to_toml(load_problem("salbp/mertens")))
    bare = load_problem(write(tmp_path / "bare.toml", """
base = "seven.toml"
[robot]
speed_factor = 2.0
[[tasks]]
id = 1
ergonomic_load = 1.0
"""))
    assert bare.ergonomic_loads == (1.0,) + (0.0,) * 6 and bare.robot.speed_factor == 2.0
    assert bare.robot_times[1] == 2.0 * bare.base_times[1] and bare.robot.cannot_do == ()


@pytest.mark.parametrize(("body", "message"), [
    ('[[tasks]]\nid = 99\nrobot_time = 1.0', r"tasks\[0\].id: no task 99 in salbp/mertens"),
    ('[[tasks]]\nid = 1\nergonomic_load = 1.5',
     r"tasks\[0\].ergonomic_load: must be between 0 and 1 .*got 1.5"),
    ('[[tasks]]\nid = 1\nergonomic_load = -0.1', r"tasks\[0\].ergonomic_load: must be >= 0"),
    ('[[tasks]]\nid = 2\nrobot_time = -3', r"tasks\[0\].robot_time: must be > 0, got -3"),
    ('[[tasks]]\nid = 2\nrobot_time = "fast"', r"tasks\[0\].robot_time: must be a finite number"),
    ('[[tasks]]\nid = 2\nrobot_time = inf', r"tasks\[0\].robot_time: must be a finite number"),
    ('[[tasks]]\nid = 2\nrobot_time = 1' + "0" * 400, r"tasks\[0\].robot_time: must be a finite"),
    ('[robot]\ntool_change_time = -1', r"robot.tool_change_time: must be >= 0, got -1"),
    ('[robot]\ncannot_do = [1]', r"robot: unknown key 'cannot_do'"),
    ('[[tasks]]\nid = 2\nrobot = false\nrobot_time = 3.0',
     r"tasks\[0\]: robot = false .* beside a robot_time"),
    ('[[tasks]]\nid = 2\nrobot = "no"', r"tasks\[0\].robot: must be true or false"),
    ('[[tasks]]\nid = 2\nspeed = 3', r"tasks\[0\]: unknown key 'speed'"),
    ('[[tasks]]\nid = 2\n[[tasks]]\nid = 2', r"tasks\[1\].id: task 2 is given twice"),
    ("".join(f"[[tasks]]\nid = {i}\nrobot = false\n" for i in range(1, 8)),
     r"tasks: robot = false for every task left: the robot can do none of them"),
    ('name = "x"', r"overlay: unknown key 'name'"),
])
def test_overlay_errors_name_the_file_and_the_field(tmp_path: Path, body: str,
                                                    message: str) -> None:
    path = write(tmp_path / "bad.toml", f'base = "salbp/mertens"\n{body}\n')
    with pytest.raises(ProblemError, match=f"^{re.escape(str(path))}: {message}"):
        load_problem(path)


def test_an_overlays_base_must_be_a_problem(tmp_path: Path) -> None:
    inner = write(tmp_path / "inner.toml", 'base = "salbp/mertens"\n')
    outer = write(tmp_path / "outer.toml", f'base = "{inner}"\n')
    at = {name: re.escape(str(path)) for name, path in (("inner", inner), ("outer", outer))}
    with pytest.raises(ProblemError, match=f"^{at['outer']}: base: {at['inner']}: base: "
                                           f"{at['outer']} is an overlay itself"):
        load_problem(outer)
    with pytest.raises(ProblemError, match=f"^{at['inner']}: base: salbp/nosuch: no such"):
        load_problem(write(inner, 'base = "salbp/nosuch"\n'))
    with pytest.raises(ProblemError, match=f"^{at['inner']}: base: must be a problem name"):
        load_problem(write(inner, "base = 3\n"))


def test_the_fatigued_human_tires_on_a_derived_product_as_on_the_airplane() -> None:
    # Beside the greedy robot the airplane's fatigued human peaks at 0.319 (docs/hrc); on the
    # derived 20- to 70-task products it peaks between 0.2 and 0.5, near its limit (0.4).
    for team in (derived(generate_product(40, 0)), derived(generate(40, 3)),
                 load_problem("salbp/kilbrid+hrc"), load_problem("salbp/mitchell+hrc")):
        env = parallel_env(problem=team, invalid_action="raise")
        summary = play_team_episode(env, GreedyRobotPolicy(team), None, 0)
        assert 0.2 < summary["peak_fatigue"] < 0.5, team.name
        assert make_human(None, team).fatigue_limit == 0.4


def test_solve_team_and_hrc_study_run_on_a_derived_product(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["solve", "salbp/jackson+hrc", "--team", "--json", "--time-limit", "20"]) == 0
    answer = json.loads(capsys.readouterr().out)
    assert answer["status"] == "optimal" and answer["human_model"] == "fatigued"
    robot = {tid for tid, _, _ in answer["schedule"]["robot"]}
    assert robot and not robot & set(load_problem("salbp/jackson+hrc").robot.cannot_do)
    out = tmp_path / "study"
    assert main(["hrc-study", "--problem", "salbp/mertens+hrc", "--seeds", "1",
                 "--robot-steps", "64", "--joint-steps", "64", "--episodes", "1", "--jobs", "1",
                 "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert report.startswith(r"# Human-robot study: salbp\/mertens\+hrc, fatigued human")
    assert "greedy robot" in (out / "summary.csv").read_text()
