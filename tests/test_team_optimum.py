"""The exact team optimum (`solve_team`): against brute force, rollouts, replays and the CLI."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from typing import ClassVar

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hrc_asp
from hrc_asp.cli import main
from hrc_asp.humans import (
    AdaptiveHuman,
    BoltzmannFatiguedHuman,
    BoltzmannHuman,
    FatiguedHuman,
    HumanModel,
    PreferenceHuman,
    Pruning,
    RandomizedHuman,
    make_human,
    quickest_wanted_task,
)
from hrc_asp.humans.fatigue import (
    fatigue_after_rest,
    fatigue_after_work,
    over_limit,
    slowed_duration,
)
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT, TeamAssembly
from hrc_asp.policies.team import GreedyRobotPolicy
from hrc_asp.problem.parts import RobotSpec
from hrc_asp.solver.team import solve_team

# A human who tires quickly, so that fatigue slows it and some assemblies pass the limit.
TIRING = {"fatigue_rate": 0.08, "recovery_rate": 0.1, "slowdown": 1.0, "fatigue_limit": 0.5}


class OpaqueFatiguedHuman(FatiguedHuman):
    """The fatigued human behind methods it overrides without declaring what the search may
    prune by (no pruning, no memo, no human time in the bound): the plain search must find
    the same optimum."""

    name = "opaque-fatigued"

    def duration(self, action: int, nominal: float) -> float:
        return super().duration(action, nominal)

    def judge(self, assembly) -> bool:
        return super().judge(assembly)


class RewrittenFatiguedHuman(HumanModel):
    """The fatigued human written anew on :class:`HumanModel`, none of FatiguedHuman's methods
    inherited, and no :class:`Pruning` declared."""

    name = "rewritten-fatigued"
    defaults: ClassVar[dict] = dict(FatiguedHuman.defaults)

    def __init__(self, problem, **options) -> None:
        super().__init__(problem, **options)
        self._loads = problem.ergonomic_loads
        self._fatigue = 0.0

    def reset(self, rng) -> None:
        super().reset(rng)
        self._fatigue = 0.0

    @property
    def fatigue(self) -> float:
        return self._fatigue

    def duration(self, action: int, nominal: float) -> float:
        return slowed_duration(nominal, self._fatigue, self.options["slowdown"])

    def work(self, action: int, dt: float) -> None:
        self._fatigue = fatigue_after_work(self._fatigue, self._loads[action],
                                           self.options["fatigue_rate"], dt)

    def rest(self, dt: float) -> None:
        self._fatigue = fatigue_after_rest(self._fatigue, self.options["recovery_rate"], dt)

    @property
    def fatigue_limit(self) -> float:
        return self.options["fatigue_limit"]

    def fatigue_after_task(self, action: int, nominal: float, fatigue: float) -> float:
        duration = slowed_duration(nominal, fatigue, self.options["slowdown"])
        return fatigue_after_work(fatigue, self._loads[action], self.options["fatigue_rate"],
                                  duration)

    def fatigue_after_idle(self, fatigue: float, dt: float) -> float:
        return fatigue_after_rest(fatigue, self.options["recovery_rate"], dt)

    def judge(self, assembly) -> bool:
        return super().judge(assembly) or over_limit(assembly.peak_fatigue, self.fatigue_limit)

    def choose(self, decision) -> int:
        return quickest_wanted_task(self.problem, decision)


class DeclaredFatiguedHuman(RewrittenFatiguedHuman):
    """The rewritten fatigued human, declaring what the fatigued human declares."""

    name = "declared-fatigued"
    pruning = Pruning(never_quicker=True, dominance=True, fatigue_verdict=True)


def loaded(n: int, seed: int) -> hrc_asp.AssemblyProblem:
    """A generated problem whose tasks carry ergonomic loads (the generator gives none)."""
    problem = hrc_asp.generate(n, seed)
    loads = np.random.default_rng(seed).uniform(0.2, 1.0, n)
    tasks = tuple(dataclasses.replace(t, ergonomic_load=round(float(load), 2))
                  for t, load in zip(problem.tasks, loads, strict=True))
    return problem.replace(tasks=tasks)


#: The team dynamics' rules the solver is checked under: the default (conflict rule
#: "redecide"), the conflict rule "wait", and the fatigue limit as a constraint.
DYNAMICS = [{}, {"conflict_rule": "wait"}, {"fatigue_constraint": True},
            {"fatigue_constraint": True, "conflict_rule": "wait"}]


def new_team(problem, model, options, dynamics=None) -> TeamAssembly:
    team = TeamAssembly(problem, make_human(model, problem, **options),
                        TeamRules(**(dynamics or {})))
    team.reset(np.random.default_rng(0))
    return team


def brute_force(problem, model, options, dynamics=None) -> float | None:
    """The least makespan of a wanted assembly over every joint action sequence the masks
    allow (no duplicate removed, nothing pruned)."""
    best = math.inf

    def visit(team: TeamAssembly) -> None:
        nonlocal best
        robot = np.flatnonzero(team.action_mask(ROBOT))
        human = np.flatnonzero(team.action_mask(HUMAN))
        for r in robot:
            for h in human:
                if r == h == team.wait and not team.running \
                        and not team.rules.fatigue_constraint:
                    continue  # never allowed by the masks (with the constraint: a rest)
                child = copy.deepcopy(team)
                child.step({ROBOT: int(r), HUMAN: int(h)})
                if child.finished:
                    if not child.unwanted:
                        best = min(best, child.clock)
                else:
                    visit(child)

    visit(new_team(problem, model, options, dynamics))
    return None if math.isinf(best) else best


def replay_schedule(problem, model, options, schedule, dynamics=None) -> TeamAssembly:
    """Play ``schedule`` through a fresh TeamAssembly: an idle agent starts its next task when
    the schedule starts it now, and waits otherwise (the robot, where it may not wait, by
    picking the human's task: the conflict rule gives it to the human)."""
    team = new_team(problem, model, options, dynamics)
    queue = {agent: [(problem.index_of[tid], start) for tid, start, _ in schedule[agent]]
             for agent in (ROBOT, HUMAN)}
    while not team.finished:
        actions = {}
        for agent in (ROBOT, HUMAN):
            todo = queue[agent]
            if agent not in team.running and todo and math.isclose(todo[0][1], team.clock,
                                                                   abs_tol=1e-9):
                actions[agent] = todo.pop(0)[0]
            else:
                actions[agent] = team.wait
        if not team.can_wait(ROBOT) and actions[ROBOT] == team.wait:
            actions[ROBOT] = actions[HUMAN]  # the robot loses a conflict: it waits
        team.step(actions)
    assert not queue[ROBOT] and not queue[HUMAN]
    return team


def rollouts(problem, model, options, seed: int, count: int, dynamics=None,
             ) -> list[tuple[float, bool]]:
    """(makespan, unwanted) of random masked joint policies, the simulated human beside the
    greedy robot, and the greedy robot beside a random human."""
    rng = np.random.default_rng(seed)
    greedy = GreedyRobotPolicy(problem)
    out = []
    for k in range(count + 2):
        team = new_team(problem, model, options, dynamics)
        while not team.finished:
            masks = {agent: team.action_mask(agent) for agent in (ROBOT, HUMAN)}
            if k == count:  # the simulated human and the greedy robot
                actions = {ROBOT: greedy.action_for(team.done_mask, team.tools[ROBOT],
                                                    masks[ROBOT]),
                           HUMAN: team.human.choose(team.decision())}
            else:
                actions = {agent: int(rng.choice(np.flatnonzero(mask)))
                           for agent, mask in masks.items()}
                if k == count + 1:
                    actions[ROBOT] = greedy.action_for(team.done_mask, team.tools[ROBOT],
                                                       masks[ROBOT])
                if actions[ROBOT] == actions[HUMAN] == team.wait and not team.running \
                        and masks[HUMAN][:-1].any():
                    actions[HUMAN] = int(np.flatnonzero(masks[HUMAN][:-1])[0])
            team.step(actions)
        out.append((team.clock, team.unwanted))
    return out


# Chosen so that faster but unwanted assemblies exist (the fatigue limit or a preference rule
# rules them out), plus one problem with no wanted assembly at all.
@pytest.mark.parametrize(("n", "seed", "model", "options"), [
    (3, 2, "fatigued", TIRING),
    (4, 3, "fatigued", TIRING),
    (4, 7, OpaqueFatiguedHuman, TIRING),
    (4, 15, "preference", {}),
    (5, 1, "fatigued", TIRING),
    (5, 6, OpaqueFatiguedHuman, TIRING),
    (5, 7, "preference", {}),
    (4, 4, "fatigued", TIRING),
])
@pytest.mark.parametrize("dynamics", DYNAMICS, ids=lambda d: "-".join(map(str, d.values())))
def test_the_optimum_is_the_brute_force_minimum(n, seed, model, options, dynamics):
    problem = loaded(n, seed)
    expected = brute_force(problem, model, options, dynamics)
    solution = solve_team(problem, model, options, rules=TeamRules(**dynamics))
    assert solution.optimal
    if expected is None:
        assert solution.makespan is None and solution.lower_bound == math.inf
        return
    assert solution.makespan == pytest.approx(expected, abs=1e-9)
    assert solution.lower_bound == solution.makespan
    assert solution.unwanted is False
    team = new_team(problem, model, options, dynamics)  # the joint actions replay it
    for actions in solution.actions:
        team.step(actions)
    assert team.finished and team.clock == solution.makespan and not team.unwanted
    assert team.peak_fatigue == pytest.approx(solution.peak_fatigue)


@pytest.mark.parametrize("rule", ["redecide", "wait"])
@pytest.mark.parametrize(("n", "seed", "robot_tasks", "limit"), [
    (4, 4, 1, 0.45), (4, 4, 2, 0.45), (5, 6, 1, 0.4), (5, 6, 2, 0.4)])
def test_the_optimum_with_forced_rests_is_the_brute_force_minimum(n, seed, robot_tasks, limit,
                                                                  rule):
    """A robot that can do one or two tasks only and the fatigue limit as a constraint: the
    best team must stop for the human's rests, a step the search has to take too (the cases
    are chosen for it)."""
    problem = loaded(n, seed)
    problem = problem.replace(robot=RobotSpec(cannot_do=problem.task_ids[robot_tasks:]))
    options = {**TIRING, "fatigue_limit": limit}
    dynamics = {"fatigue_constraint": True, "conflict_rule": rule}
    expected = brute_force(problem, "fatigued", options, dynamics)
    solution = solve_team(problem, "fatigued", options, rules=TeamRules(**dynamics))
    assert solution.optimal and solution.makespan == pytest.approx(expected, abs=1e-9)
    team = new_team(problem, "fatigued", options, dynamics)
    for actions in solution.actions:
        team.step(actions)
    assert team.finished and team.clock == solution.makespan and not team.unwanted
    assert team.rests >= 1, "the optimum rests here"


def test_a_hand_checked_chain():
    """Two tasks, the second after the first, one tool: the robot is slower (speed factor 1.5),
    so the human doing both in a row (10 + 6 = 16) beats any share with the robot."""
    problem = hrc_asp.parse_problem("""
        tasks = [
            { id = 1, name = "a", base_time = 10.0, tool = 1, after = [] },
            { id = 2, name = "b", base_time = 6.0, tool = 1, after = [1] },
        ]
        [problem]
        name = "chain"
        tool_change_time = 0.0
        [robot]
        speed_factor = 1.5
        """)
    solution = solve_team(problem, "preference")
    assert solution.optimal and solution.makespan == 16.0
    assert solution.schedule == {"robot": [], "human": [[1, 0.0, 10.0], [2, 10.0, 16.0]]}
    # Nothing runs at 0 or 10, so the robot may not WAIT: it picks the human's task and loses.
    assert solution.actions == [{ROBOT: 0, HUMAN: 0}, {ROBOT: 1, HUMAN: 1}]
    assert solution.nodes >= 1 and solution.peak_fatigue == 0.0


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(2, 5), seed=st.integers(0, 10_000), tiring=st.booleans(),
       dynamics=st.sampled_from(DYNAMICS))
def test_no_rollout_beats_the_optimum(n, seed, tiring, dynamics):
    problem = loaded(n, seed)
    model, options = ("fatigued", TIRING) if tiring else ("preference", {})
    solution = solve_team(problem, model, options, rules=TeamRules(**dynamics), time_limit=30.0)
    assert solution.optimal
    wanted = [t for t, unwanted in rollouts(problem, model, options, seed, 25, dynamics)
              if not unwanted]
    if solution.makespan is None:
        assert not wanted
        return
    assert all(t >= solution.makespan - 1e-9 for t in wanted)
    replayed = replay_schedule(problem, model, options, solution.schedule, dynamics)
    assert replayed.clock == pytest.approx(solution.makespan, abs=1e-9)
    assert not replayed.unwanted
    team = new_team(problem, model, options, dynamics)  # the joint actions replay it too
    for actions in solution.actions:
        team.step(actions)
    assert team.finished and team.clock == solution.makespan
    assert team.schedule() == {a: [tuple(w) for w in ws] for a, ws in solution.schedule.items()}


def test_a_time_limit_gives_a_sound_bound():
    problem = loaded(5, 7)
    exact = solve_team(problem, "fatigued", TIRING)
    cut = solve_team(problem, "fatigued", TIRING, time_limit=0.0)  # stops at the root
    assert exact.optimal and exact.makespan is not None and not cut.optimal
    assert cut.makespan is None and cut.nodes == 0
    assert 0 < cut.lower_bound <= exact.makespan + 1e-9
    assert cut.to_dict()["lower_bound"] == cut.lower_bound


# ---------------------------------------------------------------- the declared pruning
def test_the_built_in_models_declare_their_pruning():
    every = Pruning(never_quicker=True, dominance=True, fatigue_verdict=True)
    assert PreferenceHuman.pruning == BoltzmannHuman.pruning == Pruning(never_quicker=True,
                                                                        dominance=True)
    assert FatiguedHuman.pruning == AdaptiveHuman.pruning == BoltzmannFatiguedHuman.pruning \
        == every
    # It overrides every method to delegate to a model drawn anew at each reset.
    assert RandomizedHuman.pruning == Pruning()


def test_a_subclass_keeps_only_the_promises_of_the_methods_it_inherits():
    assert OpaqueFatiguedHuman.pruning == Pruning()  # duration and judge overridden
    assert RewrittenFatiguedHuman.pruning == Pruning()

    class Judging(FatiguedHuman):
        def judge(self, assembly) -> bool:
            return False

    class Choosing(FatiguedHuman):
        def choose(self, decision) -> int:
            return decision.wait

    class Redeclared(Judging):
        pruning = Pruning(never_quicker=True)

    assert Judging.pruning == Pruning(never_quicker=True)
    assert Choosing.pruning == FatiguedHuman.pruning
    assert Redeclared.pruning == Pruning(never_quicker=True)


@pytest.mark.parametrize("dynamics", DYNAMICS, ids=lambda d: "-".join(map(str, d.values())))
def test_a_declared_capability_gets_the_pruning(dynamics):
    """A model that does not inherit FatiguedHuman's methods but declares their pruning is
    searched as the fatigued human is (the same nodes); undeclared, it is still solved
    exactly, by the plain search."""
    problem = loaded(5, 1)
    rules = TeamRules(**dynamics)
    builtin = solve_team(problem, "fatigued", TIRING, rules=rules)
    declared = solve_team(problem, DeclaredFatiguedHuman, TIRING, rules=rules)
    plain = solve_team(problem, RewrittenFatiguedHuman, TIRING, rules=rules)
    # (the fatigued human's optimum here is checked against brute force above)
    assert builtin.optimal and declared.optimal and plain.optimal
    assert declared.makespan == plain.makespan == builtin.makespan is not None
    assert declared.nodes == builtin.nodes < plain.nodes
    assert declared.actions == builtin.actions


def test_the_command_line_json(capsys, airplane):
    code = main(["solve", "airplane", "--team", "--human-model", "preference", "--json"])
    out, err = capsys.readouterr()
    assert code == 0 and err == ""
    doc = json.loads(out)
    assert set(doc) == {"makespan", "schedule", "optimal", "lower_bound", "unwanted",
                        "peak_fatigue", "nodes", "wall_time_s", "human_model", "actions",
                        "status"}
    assert doc["optimal"] and doc["unwanted"] is False and doc["human_model"] == "preference"
    assert doc["lower_bound"] == doc["makespan"] and doc["peak_fatigue"] == 0.0
    assert set(doc["schedule"]) == {"robot", "human"}
    ids = sorted(w[0] for works in doc["schedule"].values() for w in works)
    assert ids == sorted(airplane.task_ids)
    assert doc["makespan"] == max(w[2] for works in doc["schedule"].values() for w in works)


def test_human_options_only_with_team(capsys):
    assert main(["solve", "airplane", "--human-model", "preference"]) == 2
    assert "--team only" in capsys.readouterr().err
