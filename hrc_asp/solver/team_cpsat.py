"""The team optimum at product size: a CP-SAT bound, replayed schedules and a local search.

:func:`schedule_team` solves the relaxation of :mod:`hrc_asp.solver.team_model` with CP-SAT;
its proven bound is a lower bound of the best wanted team makespan. Every schedule CP-SAT finds
becomes a plan (each agent's tasks in start order, and the human's rests where the schedule
has them) and is replayed through the real dynamics and human model
(:mod:`hrc_asp.solver.team_replay`); the best wanted replay is improved by a local search in
the same dynamics. The answer is an assembly the dynamics reach, with the joint actions that
replay it, and the bound.

What the relaxation may assume is read from the human model's declared promises
(:class:`~hrc_asp.humans.base.Pruning`): its eq. 18 times only where it is never quicker, the
preference rules only where they are its verdict, the fatigue cuts only for the fatigued
model's own equations (:func:`~hrc_asp.solver.team_model.fatigue_law`), and the rule that the
human always starts a task when nothing is in progress only without the fatigue constraint
(under it the team may stand still while the human rests).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import numpy as np

from hrc_asp.humans.base import HumanModel
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import HUMAN, ROBOT
from hrc_asp.problem.graph import ancestor_masks
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.solver.team_model import TIME_SCALE, TeamModel, fatigue_law
from hrc_asp.solver.team_replay import AGENTS, Plan, Replay, Replayer, improve

#: Share of the time limit CP-SAT's search may use (the rest goes to the local search).
CPSAT_SHARE = 0.6
#: Share of the time limit a search for a first wanted assembly may use, where none is known.
FIRST_SHARE = 0.15
#: CP-SAT workers (the benchmarks' machine has 2 cores).
DEFAULT_TEAM_WORKERS = 2
#: CP-SAT schedules kept for replay (the latest found).
KEPT_SCHEDULES = 40


@dataclass(frozen=True)
class ScheduledTeam:
    """What :func:`schedule_team` found: the best wanted replay (None if none), a proven lower
    bound of the best wanted makespan, and the work done."""

    replay: Replay | None
    lower_bound: float
    bound_proven: bool  # CP-SAT proved its relaxation's optimum (the bound is the relaxation's)
    schedules: int  # CP-SAT schedules replayed
    replays: int


def relaxation_settings(human: HumanModel, rules: TeamRules) -> dict[str, object]:
    """What the relaxation may assume of ``human`` under ``rules`` (module docstring), as
    :class:`~hrc_asp.solver.team_model.TeamModel`'s keyword arguments."""
    law = fatigue_law(human)
    pruning = type(human).pruning
    if law is not None:
        stretch: float | None = law.slowdown * law.limit
    else:
        stretch = 0.0 if type(human).duration is HumanModel.duration else None
    return {"never_quicker": pruning.never_quicker, "rules": pruning.dominance, "law": law,
            "human_always_starts": not rules.fatigue_constraint, "human_stretch": stretch}


def schedule_team(problem: AssemblyProblem, human: HumanModel, rules: TeamRules, *,
                  time_limit: float, seed: int = 0, incumbent: Replay | None = None,
                  workers: int = DEFAULT_TEAM_WORKERS) -> ScheduledTeam:
    """The best wanted team assembly found in ``time_limit`` seconds, and a proven bound.

    :param incumbent: a wanted assembly already known (its makespan caps the model's horizon,
        its schedule is CP-SAT's hint).
    :param seed: the seed the human model is reset with at every replay (as ``solve_team``).
    """
    from ortools.sat.python import cp_model

    started = time.perf_counter()
    deadline = started + time_limit
    replayer = Replayer(problem, human, rules, seed)
    rng = np.random.default_rng(seed)
    best = incumbent
    first = greedy_plan(problem)
    first_replay = replayer(first)
    if first_replay.unwanted and best is None:  # search for a wanted one first
        first, first_replay = improve(replayer, first, first_replay, started + FIRST_SHARE
                                      * time_limit, rng, stop_when_wanted=True)
    if _better(first_replay, best):
        best = first_replay
    horizon = _horizon(problem, best)
    team = TeamModel(problem, cp_model, horizon=horizon, **relaxation_settings(human, rules))
    hint = best if best is not None else first_replay
    team.hint({agent: [(problem.index_of[tid], start, end) for tid, start, end in works]
               for agent, works in hint.schedule.items()})
    kept: list[dict[str, list[tuple[int, float, float]]]] = []

    class Keep(cp_model.CpSolverSolutionCallback):
        def on_solution_callback(self) -> None:
            kept.append(team.schedule(self.Value))
            del kept[:-KEPT_SCHEDULES]

    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = max(0.05, CPSAT_SHARE * (deadline
                                                                     - time.perf_counter()))
    solver.parameters.num_workers = workers
    solver.parameters.random_seed = seed
    status = solver.Solve(team.model, Keep())
    bound, proven = _bound(cp_model, solver, status, horizon)
    for schedule in reversed(kept):  # the best first
        for plan in plans_of(schedule, problem.n_tasks):
            replay = replayer(plan)
            if _better(replay, best):
                best = replay
    if time.perf_counter() < deadline and (best is None or best.makespan > bound + 1e-9):
        if best is None:  # on from the search for a wanted one
            plan, start_replay = first, first_replay
        else:
            plan = Plan({agent: tuple(problem.index_of[w[0]] for w in best.schedule[agent])
                         for agent in AGENTS}, (0,) * problem.n_tasks)
            start_replay = replayer(plan)
        _, found = improve(replayer, plan, start_replay, deadline, rng)
        if _better(found, best):
            best = found
    if best is not None:
        bound = min(bound, best.makespan)
    return ScheduledTeam(best, bound, proven, len(kept), replayer.calls)


def team_lower_bound(problem: AssemblyProblem, human: HumanModel, rules: TeamRules | None = None,
                     *, time_limit: float = 10.0, workers: int = DEFAULT_TEAM_WORKERS) -> float:
    """A proven lower bound of the best wanted team makespan beside ``human`` (CP-SAT on the
    relaxation alone, ``time_limit`` seconds): no robot beside this human, whatever its
    decisions, finishes a wanted assembly sooner. A robot learner's best response beside a
    simulated human is a team assembly too, so it is bounded by this as well."""
    from ortools.sat.python import cp_model

    rules = TeamRules() if rules is None else rules
    horizon = _horizon(problem, None)
    team = TeamModel(problem, cp_model, horizon=horizon, **relaxation_settings(human, rules))
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = time_limit
    solver.parameters.num_workers = workers
    return _bound(cp_model, solver, solver.Solve(team.model), horizon)[0]


def greedy_plan(problem: AssemblyProblem) -> Plan:
    """A first plan: tasks by longest remaining path first, each to the agent whose list
    (robot times for the robot) is shorter so far."""
    n = problem.n_tasks
    ancestors = ancestor_masks(problem.prerequisite_masks)
    base, robot = problem.base_times, problem.robot_times
    tail = [base[i] + sum(base[j] for j in range(n) if ancestors[j] >> i & 1) for i in range(n)]
    order = sorted(range(n), key=lambda i: (ancestors[i].bit_count(), -tail[i], i))
    load = {HUMAN: 0.0, ROBOT: 0.0}
    queues: dict[str, list[int]] = {HUMAN: [], ROBOT: []}
    for i in order:
        agent = HUMAN
        if problem.robot_can_do[i] and load[ROBOT] + robot[i] < load[HUMAN] + base[i]:
            agent = ROBOT
        load[agent] += robot[i] if agent == ROBOT else base[i]
        queues[agent].append(i)
    return Plan({agent: tuple(queue) for agent, queue in queues.items()}, (0,) * n)


def plans_of(schedule: dict[str, list[tuple[int, float, float]]], n_tasks: int) -> list[Plan]:
    """The plans of a CP-SAT schedule: its lists without rests, and with a rest before each
    task the human starts after an idle time."""
    queues = {agent: tuple(work[0] for work in schedule[agent]) for agent in AGENTS}
    holds = [0] * n_tasks
    works = schedule[HUMAN]
    for before, work in itertools.pairwise(works):
        if work[1] > before[2] + 1e-9:
            holds[work[0]] = 1
    plans = [Plan(queues, (0,) * n_tasks)]
    if any(holds):
        plans.append(Plan(queues, tuple(holds)))
    return plans


def _better(replay: Replay, best: Replay | None) -> bool:
    return not replay.unwanted and (best is None or replay.makespan < best.makespan - 1e-9)


def _horizon(problem: AssemblyProblem, best: Replay | None) -> int:
    """The model's horizon in integer units: the incumbent's makespan, else a generous one (one
    agent doing everything at its slowest, twice, and 100 t.u. per task)."""
    if best is not None:
        return math.floor(best.makespan * TIME_SCALE) + 1
    slowest = sum(max(b, r) for b, r in zip(problem.base_times, problem.robot_times,
                                             strict=True))
    change = max(problem.tool_change_time, problem.robot_tool_change_time,
                 *problem.times.setup_times.flat)
    corrections = float(np.clip(problem.correction_matrix, 0, None).sum())
    return math.ceil(TIME_SCALE * (2 * (slowest + corrections + problem.n_tasks * change)
                                   + 100 * problem.n_tasks))


def _bound(cp_model: object, solver: object, status: int, horizon: int) -> tuple[float, bool]:
    """The proven lower bound of a solve in t.u., and whether CP-SAT proved its optimum.

    The model holds the schedules up to ``horizon``: where it has none, every wanted
    assembly ends later (an incumbent's makespan caps the bound afterwards)."""
    if status == cp_model.OPTIMAL:
        return solver.ObjectiveValue() / TIME_SCALE, True
    if status == cp_model.INFEASIBLE:
        return horizon / TIME_SCALE, True
    found = solver.BestObjectiveBound()
    if math.isfinite(found):
        return max(0.0, math.ceil(found - 1e-6) / TIME_SCALE), False
    return 0.0, False
