"""Rules written once and used everywhere: the open-task rule, the stochastic time draw, the
environments' option checks and the error classes of bad input."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from problems import AIRPLANE

import hrc_asp
from hrc_asp import AssemblyMDP
from hrc_asp.envs import AssemblySequenceEnv, hrc_assembly_v0
from hrc_asp.envs.options import check_invalid_action, check_max_steps, check_render_mode
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.errors import ConfigurationError, InvalidActionError
from hrc_asp.humans import make_human
from hrc_asp.mdp.reward import RewardNormalizer
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly
from hrc_asp.mdp.times import MIN_TIME_FRACTION, draw_task_time
from hrc_asp.problem import BeforeRule, RobotSpec, has_wanted_sequence
from hrc_asp.problem.graph import dependant_lists, is_open, open_after, open_tasks
from hrc_asp.solver.dp import _DynamicProgram

problems = st.builds(
    lambda n, seed, p: hrc_asp.generate(n, seed, edge_probability=p, n_preferences=0),
    st.integers(1, 12), st.integers(0, 100_000), st.floats(0.0, 0.7))


def open_by_ids(problem: hrc_asp.AssemblyProblem, done_mask: int) -> int:
    """The open tasks spelled out on task ids: not done, every ``after`` task done."""
    done_ids = {t.id for a, t in enumerate(problem.tasks) if done_mask >> a & 1}
    return sum(1 << a for a, t in enumerate(problem.tasks)
               if t.id not in done_ids and set(t.after) <= done_ids)


# ---------------------------------------------------------------- the open-task rule
@settings(max_examples=60, deadline=None)
@given(problems, st.data())
def test_open_tasks_is_the_rule_on_task_ids(problem, data):
    done_masks = data.draw(st.lists(st.integers(0, problem.full_mask), min_size=1, max_size=8))
    for done in done_masks:
        expected = open_by_ids(problem, done)
        assert open_tasks(done, problem.prerequisite_masks) == expected
        assert problem.open_tasks(done) == expected
        for a, prerequisites in enumerate(problem.prerequisite_masks):
            assert is_open(a, done, prerequisites) is bool(expected >> a & 1)
    array = np.array(done_masks, dtype=np.int64)
    for a, prerequisites in enumerate(problem.prerequisite_masks):
        assert is_open(a, array, prerequisites).tolist() == [
            bool(open_by_ids(problem, done) >> a & 1) for done in done_masks]


@settings(max_examples=40, deadline=None)
@given(problems, st.integers(0, 2**32 - 1))
def test_every_layer_sees_the_same_open_tasks(problem, seed):
    """The MDP's mask, the team's task mask, the solver's layer test and feasibility agree."""
    rng = np.random.default_rng(seed)
    mdp = AssemblyMDP(problem)
    team = TeamAssembly(problem, make_human("preference", problem))
    solver = _DynamicProgram(problem, None)
    done, sequence = 0, []
    while True:
        expected = open_by_ids(problem, done)
        mdp.done_mask = team.done_mask = done
        assert mdp.valid_mask == expected
        assert team.task_mask(HUMAN) == expected
        memory = np.zeros(1, dtype=np.int64)
        allowed = [bool(solver.allowed(a, np.array([done]), memory, len(sequence))[0])
                   for a in range(problem.n_tasks)]
        assert allowed == [bool(expected >> a & 1) for a in range(problem.n_tasks)]
        if done == problem.full_mask:
            break
        action = int(rng.choice([a for a in range(problem.n_tasks) if expected >> a & 1]))
        assert not problem.is_feasible([*sequence, action, action])
        sequence.append(action)
        done |= 1 << action
    assert problem.is_feasible(sequence)


@settings(max_examples=40, deadline=None)
@given(problems, st.integers(0, 2**32 - 1))
def test_open_after_one_step_is_the_rule(problem, seed):
    """The MDP's step works out the next mask from the last one (open_after); along random
    sequences, twice (the second episode reads the masks the first remembered), it is the
    rule on task ids."""
    rng = np.random.default_rng(seed)
    dependants = dependant_lists(problem.prerequisite_masks)
    mdp = AssemblyMDP(problem)
    for _ in range(2):
        mdp.reset()
        done = 0
        while done != problem.full_mask:
            expected = open_by_ids(problem, done)
            assert mdp.valid_mask == expected
            action = int(rng.choice([a for a in range(problem.n_tasks) if expected >> a & 1]))
            assert open_after(expected, done, action, dependants[action],
                              problem.prerequisite_masks) == open_by_ids(problem,
                                                                         done | 1 << action)
            mdp.step(action)
            done |= 1 << action


def test_before_rules_act_as_prerequisites_in_the_wanted_search():
    # 1 -> 2 is the only order; "2 before 1" is unwanted, so no wanted sequence is left.
    problem = hrc_asp.parse_problem("""
[problem]
name = "two"
tool_change_time = 1.0
[[tasks]]
id = 1
base_time = 1.0
tool = 1
[[tasks]]
id = 2
base_time = 1.0
tool = 1
after = [1]
""")
    assert has_wanted_sequence(problem)
    blocked = problem.replace(preferences=(BeforeRule(first=1, then=2),))
    assert has_wanted_sequence(blocked) is False


# ---------------------------------------------------------------- the stochastic time draw
@pytest.mark.parametrize("mean", [0.5, 11.0, 67.0])
def test_draw_task_time_is_one_clipped_normal_draw(mean):
    draws = [draw_task_time(np.random.default_rng(seed), mean, 0.1) for seed in range(50)]
    expected = [max(float(np.random.default_rng(seed).normal(mean, 0.1 * mean)),
                    MIN_TIME_FRACTION * mean) for seed in range(50)]
    assert draws == expected
    assert draw_task_time(np.random.default_rng(0), mean, 0.0) == mean
    assert draw_task_time(np.random.default_rng(0), mean, 500.0) >= MIN_TIME_FRACTION * mean


def test_the_mdp_and_the_team_draw_their_times_with_draw_task_time():
    mdp = AssemblyMDP(AIRPLANE, stochastic=True)
    mdp.reset(rng=np.random.default_rng(7))
    replay = np.random.default_rng(7)
    for tid in [7, 1, 8, 4, 5, 2, 6, 3]:
        action = AIRPLANE.index_of[tid]
        expected = draw_task_time(replay, mdp.task_time(action), mdp.std_fraction)
        before = mdp.assembly_time
        mdp.step(action)
        assert mdp.assembly_time - before == pytest.approx(expected, rel=1e-12)

    team = TeamAssembly(AIRPLANE, make_human("preference", AIRPLANE), TeamRules(stochastic=True))
    team.reset(np.random.default_rng(3))
    replay = np.random.default_rng(3)
    human, robot = AIRPLANE.index_of[7], AIRPLANE.index_of[1]
    expected = {HUMAN: draw_task_time(replay, team.expected_time(HUMAN, human), 0.1),
                ROBOT: draw_task_time(replay, team.expected_time(ROBOT, robot), 0.1)}
    team.step({HUMAN: human, ROBOT: robot})
    assert {w.agent: w.end - w.start for w in team.works} == expected


# ---------------------------------------------------------------- environment options
ENVS = {
    "AssemblySequenceEnv": lambda **kw: AssemblySequenceEnv(**kw),
    "parallel_env": lambda **kw: hrc_assembly_v0.parallel_env(**kw),
    "RobotAssistEnv": lambda **kw: RobotAssistEnv(**kw),
}


@pytest.mark.parametrize("name", ENVS)
@pytest.mark.parametrize(("option", "value", "message"), [
    ("render_mode", "video", "render_mode must be one of"),
    ("invalid_action", "ignore", "invalid_action must be "),
    # (the bound differs: the single-agent env's N, the team envs' 1; test_action_checks)
    ("max_steps", 0, "max_steps must be an integer >= "),
    ("invalid_penalty", float("nan"), "invalid_penalty must be a finite number, got nan"),
])
def test_every_environment_refuses_bad_options_as_configuration_errors(name, option, value,
                                                                       message):
    if name == "parallel_env" and option == "max_steps":  # PettingZoo's name of the limit
        option, message = "max_cycles", message.replace("max_steps", "max_cycles")
    with pytest.raises(ConfigurationError, match=re.escape(message)):
        ENVS[name](**{option: value})


def test_option_messages_name_the_choices():
    with pytest.raises(ConfigurationError, match=re.escape(
            "invalid_action must be 'raise', 'penalize' or 'terminate', got 'x'")):
        AssemblySequenceEnv(invalid_action="x")
    with pytest.raises(ConfigurationError, match=re.escape(
            "invalid_action must be 'penalize' or 'raise', got 'terminate'")):
        hrc_assembly_v0.parallel_env(invalid_action="terminate")
    with pytest.raises(ConfigurationError, match=re.escape(
            "render_mode must be one of ['ansi', 'human', 'rgb_array'] or None, got 'video'")):
        AssemblySequenceEnv(render_mode="video")
    assert check_invalid_action("raise", ("raise",)) == "raise"
    assert check_render_mode(None, ["ansi"]) is None
    assert check_max_steps(None, 8) == 80 and type(check_max_steps(np.int64(9), 8)) is int


def test_human_and_robot_options_are_configuration_errors(tiny_problem):
    human = make_human("fatigued", AIRPLANE)
    with pytest.raises(ConfigurationError, match="human_options cannot be given"):
        hrc_assembly_v0.parallel_env(human_model=human, human_options={"slowdown": 0.1})
    with pytest.raises(ConfigurationError, match="another problem"):
        RobotAssistEnv(tiny_problem, human_model=human)
    with pytest.raises(ConfigurationError, match="robot can do none"):
        RobotAssistEnv(AIRPLANE.replace(robot=RobotSpec(cannot_do=AIRPLANE.task_ids)))
    with pytest.raises(ConfigurationError, match="unknown human model 'nobody'"):
        hrc_assembly_v0.parallel_env(human_model="nobody")


def test_unknown_agents_are_invalid_actions():
    env = hrc_assembly_v0.parallel_env()
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match="unknown agent 'referee'"):
        env.step({"referee": 0})


@pytest.mark.parametrize("make", [
    lambda: AssemblyMDP(AIRPLANE, std_fraction=-0.1),
    lambda: TeamRules(std_fraction=None),
    lambda: RewardNormalizer(window=0),
    lambda: RewardNormalizer(n_std=float("inf")),
    lambda: RewardNormalizer().record(float("nan")),
    lambda: hrc_asp.generate(0),
    lambda: hrc_asp.generate(3, seed=-1),
    lambda: hrc_asp.generate(3, edge_probability=2.0),
])
def test_bad_arguments_of_the_dynamics_and_the_generator_are_configuration_errors(make):
    with pytest.raises(ConfigurationError):
        make()


def test_topological_order_and_closure_of_bit_masks():
    from hrc_asp.problem.graph import ancestor_masks, topological_order

    prerequisites = [0, 0b1, 0b10, 0b101]  # 1 after 0, 2 after 1, 3 after 0 and 2
    order = topological_order(prerequisites)
    assert sorted(order) == [0, 1, 2, 3]
    assert all(order.index(j) < order.index(i) for i, mask in enumerate(prerequisites)
               for j in range(4) if mask >> j & 1)
    assert ancestor_masks(prerequisites) == [0, 0b1, 0b11, 0b111]
    cyclic = [0b10, 0b1, 0]  # 0 and 1 wait for each other
    assert topological_order(cyclic) is None
    assert ancestor_masks(cyclic) == [0b11, 0b11, 0]


@pytest.mark.parametrize("seed", range(5))
def test_descendants_are_the_tasks_that_wait(seed):
    from hrc_asp.problem.validation import descendants

    problem = hrc_asp.generate(14, seed, edge_probability=0.3)
    after = {t.id: set(t.after) for t in problem.tasks}

    def waits_for(task: int, other: int) -> bool:
        return other in after[task] or any(waits_for(p, other) for p in after[task])

    expected = {t: {u for u in after if waits_for(u, t)} for t in after}
    assert descendants(problem) == expected
