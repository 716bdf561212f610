"""Setup attributes above the problem model: the environments' observations, the team's
per-agent setups, the learners, the command line's summaries and the generator."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hrc_asp
from hrc_asp.cli import main
from hrc_asp.cli.play import introduction
from hrc_asp.envs.assembly_sequence import AssemblySequenceEnv, make_assembly_sequence
from hrc_asp.envs.hrc_assembly_v0 import parallel_env
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.envs.team_observation import TeamObservation
from hrc_asp.errors import ConfigurationError, PolicyFileError
from hrc_asp.experiments.play import PlaySession
from hrc_asp.humans import make_human
from hrc_asp.mdp.agents import HUMAN, ROBOT
from hrc_asp.mdp.team import TeamAssembly
from hrc_asp.policies import load_policy, rollout
from hrc_asp.policies.baselines import GreedyPolicy
from hrc_asp.policies.team.baselines import GreedyRobotPolicy
from hrc_asp.problem.generator import DIRECTIONS, SetupSpec, generate, parse_setup_specs
from hrc_asp.problem.io import load_problem, parse_problem, problem_to_toml
from hrc_asp.problem.product import generate_product
from hrc_asp.problem.summary import change_counts, describe_changes, setup_lines

#: Three free tasks; a tool, a direction with a matrix and a fixture of one change time; a
#: robot whose own tool change time is 5.
TEXT = """
[problem]
name = "directions"
tool_change_time = 2.0

[robot]
speed_factor = 1.0
tool_change_time = 5.0

[[setups]]
name = "direction"
change_time = 1.0
values = ["+x", "-x", "+z"]
matrix = [[0, 1, 3], [1, 0, 3], [3, 3, 0]]

[[setups]]
name = "fixture"
change_time = 0.5

[[tasks]]
id = 1
base_time = 4.0
tool = 1
setup = { direction = "+z", fixture = "A" }

[[tasks]]
id = 2
base_time = 3.0
tool = 2
setup = { direction = "+x", fixture = "A" }

[[tasks]]
id = 3
base_time = 2.0
tool = 1
setup = { direction = "-x", fixture = "B" }
"""


@pytest.fixture
def problem():
    return parse_problem(TEXT)


# ---------------------------------------------------------------------- the assembly env
def test_the_observation_shows_each_attributes_code_after_the_tool(problem):
    env = AssemblySequenceEnv(problem, invalid_action="raise")
    # Tasks, tool 0..2, direction 0..3 (+x -x +z), fixture 0..2 (A B).
    assert env.observation_space.nvec.tolist() == [2, 2, 2, 3, 4, 3]
    observation, _ = env.reset(seed=0)
    assert observation.tolist() == [0, 0, 0, 0, 0, 0]
    observation, *_, info = env.step(0)  # task 1: tool 1, +z, A
    assert observation.tolist() == [1, 0, 0, 1, 3, 1]
    observation, *_, info = env.step(2)  # task 3: tool 1, -x, B
    assert observation.tolist() == [1, 0, 1, 1, 2, 2]
    assert info["deterministic_time"] == 4.0 + 2.0 + 3.0 + 0.5  # +z -> -x is 3, A -> B 0.5
    observation, _, terminated, _, info = env.step(1)  # task 2: tool 2, +x, A
    assert terminated and observation.tolist() == [1, 1, 1, 2, 1, 1]
    assert info["deterministic_time"] == 9.5 + 3.0 + 2.0 + 1.0 + 0.5


def test_the_text_picture_names_the_values_held(problem):
    env = AssemblySequenceEnv(problem, render_mode="ansi")
    env.reset(seed=0)
    assert "tool -, direction -, fixture -, clock" in env.render()
    env.step(0)
    assert "tool 1, direction +z, fixture A, clock 4.00" in env.render()


def test_the_history_digits_follow_the_attributes(problem):
    env = AssemblySequenceEnv(problem, observe_history=True, invalid_action="raise")
    assert env.observation_space.nvec.tolist() == [2, 2, 2, 3, 4, 3, 4, 2]
    env.reset(seed=0)
    assert env.step(1)[0].tolist() == [0, 1, 0, 2, 1, 1, 2, 0]


@pytest.mark.filterwarnings("ignore:.*different from the unwrapped version")
@pytest.mark.parametrize("observation_format", ["flat", "box", "dict"])
def test_the_environment_with_attributes_passes_gymnasiums_checker(problem, observation_format):
    env = make_assembly_sequence(problem, observation_format=observation_format)
    check_env(env.unwrapped if observation_format == "flat" else env, skip_render_check=True)


def test_greedy_reads_every_attribute_held_from_the_observation(problem):
    # First task 3 (2.0); then, with tool 1, -x, B held: task 2 is 3 + 2 + 1 + 0.5 = 6.5,
    # task 1 is 4 + 0 + 3 + 0.5 = 7.5; last task 1: 4 + 2 + 3 = 9.
    result = hrc_asp.train("greedy", problem, episodes=1, seed=0)
    env = AssemblySequenceEnv(problem, invalid_action="raise")
    observation, info = env.reset(seed=0)
    policy = GreedyPolicy(problem)
    for _ in range(3):
        observation, *_, info = env.step(policy.act(observation, info["action_mask"]))
    assert env.sequence() == [3, 2, 1] and info["deterministic_time"] == 17.5
    assert result.records[0].deterministic_time == 17.5


def test_q_learning_keys_hold_the_attributes_and_its_table_loads_back(problem, tmp_path):
    result = hrc_asp.train("qlearning", problem, episodes=20, seed=0)
    policy = result.policy
    assert policy.setup_sizes == (3, 2)
    assert {len(key) for key in policy.table} == {4}  # done set, tool, direction, fixture
    loaded = load_policy(policy.save(tmp_path / "q"))
    assert loaded.setup_sizes == (3, 2) and loaded.table.keys() == policy.table.keys()
    loaded.check_spaces(AssemblySequenceEnv(problem).observation_space, None)


def test_model_based_learns_what_a_direction_change_costs(tmp_path):
    """Direction changes of 3 t.u. on eight tasks: the learned cost of one is near 3, and the
    saved policy plays the optimum (90.5 t.u., by the exact DP)."""
    problem = generate(8, 2, setups=(SetupSpec("direction", 6, 3.0),), n_preferences=0)
    assert hrc_asp.solve(problem).optimal_time == 90.5
    policy = hrc_asp.train("model-based", problem, episodes=60, seed=0).policy
    tool, direction = (np.array(a.values) for a in problem.times.attributes)
    only_direction = (tool[:, None] == tool[None, :]) & (direction[:, None] != direction[None, :])
    assert policy.costs.transition[:8][only_direction] == pytest.approx(3.0, abs=0.5)
    loaded = load_policy(policy.save(tmp_path / "mb"))
    assert np.array_equal(loaded.costs.transition, policy.costs.transition)
    for played in (policy, loaded):
        env = AssemblySequenceEnv(problem, invalid_action="raise")
        assert rollout(played, env, seed=0)["deterministic_time"] == 90.5


# ---------------------------------------------------------------------- the team
def team_of(problem) -> TeamAssembly:
    team = TeamAssembly(problem, make_human("preference", problem))
    team.reset(np.random.default_rng(0))
    return team


def test_each_agent_pays_its_own_changes_and_the_robot_only_its_own_tool_time(problem):
    team = team_of(problem)
    team.step({HUMAN: 0, ROBOT: 1})  # human task 1 (4.0), robot task 2 (3.0)
    assert team.clock == 3.0
    # The robot (tool 2, +x, A held) takes task 3: 2 + its tool change 5 + +x -> -x 1 + A -> B
    # 0.5; the human's tool change time (2) and the direction of the human's task do not count.
    assert team.expected_time(ROBOT, 2) == 8.5
    team.step({HUMAN: team.wait, ROBOT: 2})
    team.step({HUMAN: team.wait, ROBOT: team.wait})
    assert team.finished and team.clock == 3.0 + 8.5


def test_the_human_changes_direction_from_its_own_task(problem):
    team = team_of(problem)
    team.step({HUMAN: 0, ROBOT: 1})
    team.step({HUMAN: team.wait, ROBOT: team.wait})  # the robot waits for the human (t = 4)
    assert team.clock == 4.0
    # The human (tool 1, +z, A held) takes task 3: 2 + no tool change + +z -> -x 3 + 0.5.
    assert team.nominal_time(HUMAN, 2) == 5.5
    team.step({HUMAN: 2, ROBOT: 2})  # both pick it: the human gets it
    assert team.finished and team.clock == 9.5 and team.conflicts == 1
    assert team.schedule() == {HUMAN: [(1, 0.0, 4.0), (3, 4.0, 9.5)], ROBOT: [(2, 0.0, 3.0)]}


def test_the_team_observation_shows_each_agents_own_attributes(problem):
    team = team_of(problem)
    view = TeamObservation(team)
    # 3N + 2T + 7 = 20, and (own, other's) one-hots of direction (4 each) and fixture (3 each).
    assert view.size == 20 + 2 * 4 + 2 * 3
    team.step({HUMAN: 0, ROBOT: 1})
    robot, human = view.vector(ROBOT), view.vector(HUMAN)
    # After the two task parts (2N) and both tools (2 x 3): direction own, other's (4 each);
    # fixture own, other's (3 each). The robot holds +x (code 1), A; the human +z (3), A.
    assert robot[12:26].tolist() == [0, 1, 0, 0, 0, 0, 0, 1, 0, 1, 0, 0, 1, 0]
    assert human[12:26].tolist() == [0, 0, 0, 1, 0, 1, 0, 0, 0, 1, 0, 0, 1, 0]
    assert robot[6:12].tolist() == [0, 0, 1, 0, 1, 0]  # own tool 2, other's tool 1
    assert robot[26] == 1.0 / view._time_scale  # the human's remaining time follows


def test_the_robots_environment_with_attributes_passes_gymnasiums_checker():
    # Not the three-task problem: an episode of it can end at the checker's first step, whose
    # reward then depends on the normalizer's history (eq. 16).
    check_env(RobotAssistEnv(generate(20, 0, setups=(SetupSpec("direction", 6),))),
              skip_render_check=True)


def test_the_greedy_robot_takes_attributes(problem):
    env = RobotAssistEnv(problem)
    robot = GreedyRobotPolicy(problem)
    observation, info = env.reset(seed=0)
    terminated = truncated = False
    while not (terminated or truncated):
        observation, _, terminated, truncated, info = env.step(
            robot.act(observation, info["action_mask"]))
    assert terminated and info["finished"]


def test_the_exact_team_optimum_counts_each_agents_changes(problem):
    """By hand: the human does task 2 (3), then task 3 (2 + tool 2 + -x 1 + fixture 0.5)
    while the robot does task 1 (4): 8.5, the best of the joint schedules."""
    found = hrc_asp.solve_team(problem, "preference")
    assert found.optimal and found.makespan == 8.5


# ---------------------------------------------------------------------- summaries
def test_the_summary_names_each_attribute(problem):
    assert setup_lines(problem) == [
        "tool: 2 values (1, 2), change time 2",
        "direction: 3 values (+x, -x, +z), change times from a 3 x 3 matrix (0 to 3)",
        "fixture: 2 values (A, B), change time 0.5"]


def test_changes_are_counted_per_attribute(problem):
    assert change_counts(problem, [1, 2, 3]) == {"tool": 2, "direction": 2, "fixture": 1}
    assert describe_changes(problem, [3, 1, 2]) == \
        "tool changes 1, direction changes 2, fixture changes 1"
    first = problem.replace(first_pickup_is_change=True)
    assert change_counts(first, [3, 1, 2])["tool"] == 2  # the first pickup counts then


def test_validate_and_stats_name_the_attributes(problem, tmp_path, capsys):
    path = tmp_path / "p.toml"
    path.write_text(TEXT)
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[1:] == [f"  setup {line}" for line in setup_lines(problem)]
    assert main(["stats", str(path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[1:4] == ["setups             " + setup_lines(problem)[0],
                        "                   " + setup_lines(problem)[1],
                        "                   " + setup_lines(problem)[2]]
    best = next(line for line in out if line.startswith("best wanted"))
    ids = [int(t) for t in best.split(":")[1].split()]
    assert out[out.index(best) + 1] == "                   " + describe_changes(problem, ids)
    assert main(["stats", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [s["name"] for s in doc["setups"]] == ["tool", "direction", "fixture"]
    assert doc["setups"][1]["matrix"] == [[0, 1, 3], [1, 0, 3], [3, 3, 0]]
    assert doc["best_wanted_changes"] == change_counts(problem, ids)


# ---------------------------------------------------------------------- the generator
def test_generated_attributes_are_seeded_and_leave_the_rest_as_it_was():
    plain = generate(12, 5)
    with_setups = generate(12, 5, setups=(SetupSpec("direction", 6),
                                          SetupSpec("fixture", 2, 0.5)))
    assert with_setups.setup_names == ("direction", "fixture")
    assert with_setups.attribute("fixture").change_time == 0.5
    assert {t.setup_value("direction") for t in with_setups.tasks} <= set(DIRECTIONS)
    assert {t.setup_value("fixture") for t in with_setups.tasks} <= {1, 2}
    assert len({t.setup_value("direction") for t in with_setups.tasks}) > 1
    assert [dataclass_without_setup(t) for t in with_setups.tasks] == list(plain.tasks)
    assert (with_setups.corrections, with_setups.preferences) == (plain.corrections,
                                                                  plain.preferences)
    again = generate(12, 5, setups=(SetupSpec("direction", 6), SetupSpec("fixture", 2, 0.5)))
    assert problem_to_toml(again) == problem_to_toml(with_setups)
    assert "setups='direction:6,fixture:2:0.5'" in with_setups.description
    product = generate_product(12, 5, setups=(SetupSpec("direction", 4),))
    assert product.attribute("direction").labels == DIRECTIONS[:4]
    assert [dataclass_without_setup(t) for t in product.tasks] == list(
        generate_product(12, 5).tasks)


def dataclass_without_setup(task):
    import dataclasses
    return dataclasses.replace(task, setup=())


def test_generate_setups_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "g.toml"
    assert main(["generate", "--tasks", "10", "--seed", "2", "--setups", "direction,gripper:3",
                 "--out", str(out)]) == 0
    problem = load_problem(out)
    assert problem.setup_names == ("direction", "gripper")
    assert problem.attribute("direction").labels == DIRECTIONS
    assert problem.attribute("gripper").labels == (1, 2, 3)
    assert problem.attribute("gripper").change_time == 1.0
    assert problem_to_toml(problem) == problem_to_toml(generate(
        10, 2, setups=(SetupSpec("direction", 6), SetupSpec("gripper", 3))))


@pytest.mark.parametrize(("text", "message"), [
    ("tool:2", "the name 'tool' is the built-in tool's"),
    ("direction,direction", "the name 'direction' is given twice"),
    ("2d:3", "must be a letter"),
    ("direction:x", "COUNT must be an integer"),
    ("direction:0", "between 1 and 64"),
    ("direction:2:-1", "change time"),
    ("a:1:2:3", "expected NAME[:COUNT[:CHANGE_TIME]]"),
])
def test_a_bad_setups_option_is_refused_naming_it(text, message, capsys):
    with pytest.raises(ConfigurationError, match=message.replace("[", r"\[")):
        parse_setup_specs(text)
    with pytest.raises(SystemExit) as exit_info:
        main(["generate", "--tasks", "4", "--setups", text])
    assert exit_info.value.code == 2
    assert "--setups" in capsys.readouterr().err


def test_the_play_introduction_gives_each_tasks_setup(problem):
    env = parallel_env(problem=problem, invalid_action="raise")
    text = introduction(PlaySession(env, GreedyRobotPolicy(problem), seed=0))
    assert "  1  task 1  (4 t.u., tool 1, direction +z, fixture A, load 0, after -)" in text
    assert ("\n  direction: 3 values (+x, -x, +z), change times from a 3 x 3 matrix (0 to 3)\n"
            in text)


@pytest.mark.parametrize(("algorithm", "key", "value", "message"), [
    ("qlearning", "setup_sizes", [0], "'setup_sizes' must be a list of integers from 1"),
    ("qlearning", "setup_sizes", "3", "'setup_sizes' must be a list of integers from 1"),
    ("qlearning", "setup_sizes", [3, 2, 4], "keys: shape must be"),
    ("model-based", "format", 1, "'format' must be 2"),
    ("model-based", "n_tasks", 4, "base: expected shape (4,)"),
])
def test_a_saved_policy_with_wrong_setup_fields_is_refused(problem, tmp_path, algorithm, key,
                                                           value, message):
    folder = hrc_asp.train(algorithm, problem, episodes=3, seed=0).policy.save(tmp_path / "p")
    meta = json.loads((folder / "policy.json").read_text())
    meta[key] = value
    (folder / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(PolicyFileError, match=re.escape(message)):
        load_policy(folder)
